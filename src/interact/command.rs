//! Commands of the client: what the panel's buttons, the desktop keys and recorded
//! sessions ask the client to do. Plain data (serialisable into pose files), so a
//! recorded session carries every command, not only the pen's poses.
#![forbid(unsafe_code)]

use serde::{Deserialize, Serialize};

use super::tools::ToolKind;
use crate::plan::Visibility;

/// What the panel asks the client to do.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum Command {
    /// Place a new tool of this kind (replacing one not yet partitioned).
    AddTool(ToolKind),
    /// Partition with the placed tool.
    Partition,
    /// Remove the placed tool.
    DiscardTool,
    /// Show, ghost or hide a region of the view.
    SetVisibility {
        /// The region's key in the view.
        key: u64,
        /// How to draw it.
        mode: Visibility,
    },
    /// Show, ghost or hide several regions of the view at once (one undo step; the
    /// command line's `--hide` / `--ghost`).
    SetVisibilityMany {
        /// The regions' keys in the view.
        keys: Vec<u64>,
        /// How to draw them.
        mode: Visibility,
    },
    /// Give a region of the view a colour (`None`: back to the palette's).
    SetRegionColor {
        /// The region's key in the view.
        key: u64,
        /// Its colour.
        color: Option<crate::plan::colors::Rgb>,
    },
    /// Switch the view to a strategy (`None`: the trunk).
    SetStrategy(Option<usize>),
    /// Start a new strategy (and switch to it).
    NewStrategy,
    /// Take the last operation out of the plan and hand its tool back to the pen, to
    /// move it and partition again.
    EditLast,
    /// Undo the last change.
    Undo,
    /// Redo.
    Redo,
    /// Move the organ (with its tools) in front of where the user now stands and
    /// looks; the plan does not change.
    Recentre,
    /// Save the plan (with its undo and redo steps) to the session's plan file.
    SavePlan,
    /// Replace the plan with the one last saved to the session's plan file, as one
    /// undo step (Undo gives back the plan as it was before).
    OpenPlan,
    /// Show this tab of the panel below the strategies; the plan does not change.
    ShowTab(PanelTab),
}

/// Which list the lower half of the panel shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PanelTab {
    /// The current view's volumes and region list.
    #[default]
    Regions,
    /// The views' clinical figures side by side.
    Compare,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pose file carries a tab switch as `{"show_tab": "compare"}`.
    #[test]
    fn a_tab_switch_is_written_and_read_back() {
        let c = Command::ShowTab(PanelTab::Compare);
        let text = serde_json::to_string(&c).unwrap();
        assert_eq!(text, r#"{"show_tab":"compare"}"#);
        assert_eq!(serde_json::from_str::<Command>(&text).unwrap(), c);
        assert!(serde_json::from_str::<Command>(r#"{"show_tab":"other"}"#).is_err());
    }
}
