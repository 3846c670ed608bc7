//! The report as CSV: one row per view (`row` = `strategy`), per region of each view
//! (`region`), per tumour of each view (`tumour`), per crossing of a vessel surface
//! (`vessel`) and per crossing of a vessel centerline (`centerline`), for
//! spreadsheets. Strategy, tumour and crossing rows are the report's own JSON
//! ([`ViewFigures`]) flattened: a nested field becomes `parent_child` columns, a
//! list of numbers `field_0`, `field_1`, …. The columns are fixed ([`COLUMNS`]),
//! whatever the plan holds, so every export has the same header; a cell is empty
//! where a row has no such figure (or it is unknown: `null` in the JSON). A figure
//! the report gains without a column here is an error, not a silent omission.

use super::ExportModel;
use crate::plan::report::ViewFigures;
use serde_json::{Map, Value};

/// The columns of every `report.csv`, in order: the row's kind and view, then the
/// strategy figures, the region's, the tumour's, and the crossings'.
pub const COLUMNS: &[&str] = &[
    "row",
    "strategy",
    "strategy_index",
    "resected_ml",
    "remnant_ml",
    "remnant_percent",
    "cut_area_cm2",
    "code",
    "region_id",
    "volume_ml",
    "tets",
    "resected",
    "visibility",
    "name",
    "material",
    "in_remnant_ml",
    "r0",
    "margin_mm",
    "margin_at_0_0",
    "margin_at_0_1",
    "margin_at_0_2",
    "margin_at_1_0",
    "margin_at_1_1",
    "margin_at_1_2",
    "vessel",
    "point_0",
    "point_1",
    "point_2",
    "radius_mm",
    "radius_from",
    "radius_source",
    "angle_deg",
    "loop_mm",
    "branching",
    "line",
    "segment",
];

/// Flattens `v` into `out` under `prefix` (lists of objects are left out: they get
/// rows of their own).
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}_{k}")
        }
    };
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| flatten(&key(k), x, out)),
        Value::Array(a) if a.iter().any(Value::is_object) => {}
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| flatten(&key(&i.to_string()), x, out)),
        // Unknown or absent: the cells of its columns stay empty.
        Value::Null => {}
        Value::String(s) => out.push((prefix.to_string(), s.clone())),
        Value::Bool(_) | Value::Number(_) => out.push((prefix.to_string(), v.to_string())),
    }
}

/// One row: its kind and its `(column, value)` cells.
type Row = Vec<(String, String)>;

fn row(kind: &str, view: &ViewFigures, cells: &Map<String, Value>) -> Row {
    let mut r = vec![
        ("row".to_string(), kind.to_string()),
        ("strategy".to_string(), view.name.clone()),
        (
            "strategy_index".to_string(),
            view.strategy.map_or(String::new(), |s| s.to_string()),
        ),
    ];
    flatten("", &Value::Object(cells.clone()), &mut r);
    r
}

/// The rows of one view: the view, its regions, its tumours, its vessel surface
/// crossings and its centerline crossings.
fn view_rows(view: &ViewFigures, model: &ExportModel) -> Result<Vec<Row>, serde_json::Error> {
    let Value::Object(mut fig) = serde_json::to_value(view)? else {
        unreachable!("a struct serialises to an object")
    };
    let tumours = fig.remove("tumours");
    let vessels = fig.remove("vessels");
    let centerlines = fig.remove("centerlines");
    fig.remove("name");
    fig.remove("strategy");
    let mut rows = vec![row("strategy", view, &fig)];
    let regions = model.views.iter().find(|v| v.strategy == view.strategy);
    for r in regions.iter().flat_map(|v| &v.regions) {
        let cells = serde_json::json!({
            "code": r.code, "region_id": r.id, "volume_ml": r.volume_ml,
            "tets": r.tets, "resected": r.resected, "visibility": r.visibility,
        });
        rows.push(row("region", view, cells.as_object().expect("an object")));
    }
    let lists = [
        ("tumour", tumours),
        ("vessel", vessels),
        ("centerline", centerlines),
    ];
    for (kind, list) in &lists {
        for t in list.iter().filter_map(Value::as_array).flatten() {
            if let Value::Object(cells) = t {
                rows.push(row(kind, view, cells));
            }
        }
    }
    Ok(rows)
}

/// The CSV text of the report `views` and the regions of `model`.
pub fn report_csv(views: &[ViewFigures], model: &ExportModel) -> Result<String, String> {
    let mut rows = Vec::new();
    for v in views {
        rows.extend(view_rows(v, model).map_err(|e| e.to_string())?);
    }
    if let Some((c, _)) = rows
        .iter()
        .flatten()
        .find(|(c, _)| !COLUMNS.contains(&c.as_str()))
    {
        return Err(format!(
            "the report's figure {c} has no column in report.csv"
        ));
    }
    let mut w = ::csv::Writer::from_writer(Vec::new());
    let err = |e: ::csv::Error| e.to_string();
    w.write_record(COLUMNS).map_err(err)?;
    for r in &rows {
        let cell = |c: &&str| {
            r.iter()
                .find(|(k, _)| k == c)
                .map_or("", |(_, v)| v.as_str())
        };
        w.write_record(COLUMNS.iter().map(cell)).map_err(err)?;
    }
    let bytes = w.into_inner().map_err(|e| e.to_string())?;
    String::from_utf8(bytes).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;
    use crate::partition::{Partition, Tool};
    use crate::plan::report::figures;
    use crate::plan::{Plan, Visibility};

    /// The report of a 10 mm box with the tumour cube [5, 10]³ (material 2) and the
    /// plane z = 4, its lower side hidden; a second strategy named with a comma.
    fn report() -> Vec<ViewFigures> {
        let mut mesh = box_mesh([4, 4, 4], [0.0; 3], [10.0; 3]);
        for t in 0..mesh.tets.len() {
            let corners = mesh.tet_points(t);
            let centroid = |k: usize| corners.iter().map(|p| p[k]).sum::<f64>() / 4.0;
            if (0..3).all(|k| centroid(k) > 5.0) {
                mesh.materials[t] = 2;
            }
        }
        let plane = Tool::Plane {
            point: [0.0, 0.0, 4.0],
            normal: [0.0, 0.0, 1.0],
        };
        let mut part = Partition::new(mesh, Tolerances::default()).unwrap();
        part.apply(&plane).unwrap();
        let mut plan = Plan::from_tools(vec![plane]).unwrap();
        plan.set_visibility(1, Visibility::Hidden);
        plan.new_strategy();
        plan.strategies[0].name = "Left, lateral".into();
        figures(&part, &plan, &[2])
    }

    #[test]
    fn nested_figures_become_columns_and_tumours_rows() {
        let model = ExportModel { views: Vec::new() };
        let text = report_csv(&report(), &model).unwrap();
        let mut r = ::csv::Reader::from_reader(text.as_bytes());
        let head = r.headers().unwrap().clone();
        let rows: Vec<::csv::StringRecord> = r.records().map(Result::unwrap).collect();
        let get = |row: usize, c: &str| {
            let k = head.iter().position(|h| h == c);
            rows[row][k.unwrap_or_else(|| panic!("no column {c}"))].to_string()
        };
        let kinds: Vec<String> = (0..rows.len()).map(|i| get(i, "row")).collect();
        assert_eq!(kinds, ["strategy", "tumour", "strategy", "tumour"]);
        assert_eq!(get(2, "strategy"), "Left, lateral");
        assert_eq!(get(2, "strategy_index"), "0");
        assert_eq!(get(0, "strategy_index"), "", "the trunk has none");
        let num = |row: usize, c: &str| get(row, c).parse::<f64>().unwrap();
        assert!((num(0, "remnant_percent") - 60.0).abs() < 1e-9);
        assert!((num(1, "in_remnant_ml") - 0.125).abs() < 1e-12);
        assert_eq!(get(1, "r0"), "false");
        // The margin from the tumour's bottom (z = 5) to the cut (z = 4).
        assert!((num(1, "margin_mm") - 1.0).abs() < 1e-9);
        assert!((num(1, "margin_at_0_2") - 5.0).abs() < 1e-9);
        assert!((num(1, "margin_at_1_2") - 4.0).abs() < 1e-9);
        assert_eq!(
            get(0, "margin_mm"),
            "",
            "a strategy row has no tumour figures"
        );
        assert_eq!(head.iter().collect::<Vec<_>>(), COLUMNS);
    }

    /// Every figure of every row kind has its column: the header is the same for a
    /// report with crossings and branching loops as for one without (and without
    /// a cut, where the margin and its place are unknown).
    #[test]
    fn every_figure_has_a_fixed_column() {
        use crate::plan::centerlines::{CenterlineCrossing, RadiusFrom};
        use crate::plan::vessels::VesselCrossing;
        let mut views = report();
        views[0].vessels.push(VesselCrossing {
            vessel: "v.ply".into(),
            point: [1.0, 2.0, 3.0],
            radius_mm: 2.0,
            angle_deg: 40.0,
            loop_mm: 14.0,
            branching: true,
        });
        views[0].centerlines.push(CenterlineCrossing {
            vessel: "v_centerline.vtp".into(),
            point: [1.0, 2.0, 3.0],
            radius_mm: None,
            radius_from: RadiusFrom::Unknown,
            radius_source: None,
            angle_deg: 40.0,
            line: 0,
            segment: 3,
        });
        views[1].tumours[0].margin_mm = None;
        views[1].tumours[0].margin_at = None;
        let model = ExportModel { views: Vec::new() };
        let text = report_csv(&views, &model).unwrap();
        let mut r = ::csv::Reader::from_reader(text.as_bytes());
        assert_eq!(r.headers().unwrap().iter().collect::<Vec<_>>(), COLUMNS);
        let rows: Vec<::csv::StringRecord> = r.records().map(Result::unwrap).collect();
        let col = |c: &str| COLUMNS.iter().position(|x| *x == c).unwrap();
        assert_eq!(&rows[2][col("branching")], "true");
        assert_eq!(&rows[3][col("segment")], "3");
        assert_eq!(&rows[3][col("radius_mm")], "", "unknown");
        let no_cut = rows.iter().rposition(|r| &r[0] == "tumour").unwrap();
        assert_eq!(&rows[no_cut][col("margin_at_0_0")], "");
        assert!(rows.iter().all(|r| r.len() == COLUMNS.len()));
    }
}
