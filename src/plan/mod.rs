//! The plan document: the ordered operations, the strategies they belong to, what is
//! shown of each region, the tool being placed, and undo/redo over all of it.
//!
//! Strategies: every operation belongs to the common trunk (`strategy: None`) or to
//! one strategy. The active strategy's operations and the trunk's are the *active
//! bits*; the others are don't-care bits, so switching strategies only re-groups
//! regions (a region of the view is a leaf code masked by the active bits) and no
//! geometry is recomputed. Visibility is kept per strategy, keyed by the masked code.
//!
//! Resected and remnant: the regions the surgeon hides are the ones taken out (hiding
//! simulates the resection, as in the paper); shown and ghosted regions are the
//! remnant.
#![forbid(unsafe_code)]

pub mod anatomy;
pub mod centerlines;
pub mod colors;
pub mod export;
pub mod file;
pub mod hash;
pub mod journal;
pub mod op_forms;
pub mod report;
pub mod vessels;

use serde::{Deserialize, Serialize};

use crate::geom::KahanSum;
use crate::partition::region::RegionStats;
use crate::partition::tool::Tool;
pub use crate::partition::MAX_OPS;

/// How a region is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Visibility {
    /// Drawn opaque.
    #[default]
    Shown,
    /// Drawn translucent.
    Ghosted,
    /// Not drawn (counted as resected).
    Hidden,
}

/// One operation of the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanOp {
    /// Stable id: given once when the operation enters the plan and never reused in
    /// it, so regions can be named by operations rather than by bit positions (which
    /// shift when an earlier operation is removed).
    pub id: u64,
    /// The cutting tool.
    pub tool: Tool,
    /// The strategy it belongs to (`None`: the common trunk).
    pub strategy: Option<usize>,
}

/// An alternative resection strategy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Strategy {
    /// Shown on the panel.
    pub name: String,
}

/// Visibility of one region in one strategy's view.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct VisibilityEntry {
    /// The view (`None`: trunk only).
    pub strategy: Option<usize>,
    /// The region: a leaf code masked by that view's active bits.
    pub key: u64,
    /// How it is drawn.
    pub mode: Visibility,
}

/// The colour the surgeon gave one region in one strategy's view (regions without
/// one take the palette's colour of their place in the view).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ColorEntry {
    /// The view (`None`: trunk only).
    pub strategy: Option<usize>,
    /// The region: a leaf code masked by that view's active bits.
    pub key: u64,
    /// Its colour.
    pub color: colors::Rgb,
}

/// The plan document.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Operations in order; operation k is bit k of every location code.
    pub ops: Vec<PlanOp>,
    /// Strategies.
    pub strategies: Vec<Strategy>,
    /// The active strategy (`None`: only the trunk's operations are active).
    pub active: Option<usize>,
    /// Non-default visibilities.
    pub visibility: Vec<VisibilityEntry>,
    /// Colours given to regions, sorted by view and key. A region split by a later
    /// operation keeps its colour on its outside half (whose key is unchanged); the
    /// inside half takes the palette's.
    #[serde(default)]
    pub colors: Vec<ColorEntry>,
    /// The tool being placed (not yet partitioned).
    pub pending: Option<Tool>,
    /// The id the next operation gets (greater than every id in `ops`).
    pub next_op_id: u64,
}

/// A plan change that is refused, with why.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// The plan is full.
    #[error("the plan holds at most {MAX_OPS} operations")]
    Full,
    /// There is no tool to partition with.
    #[error("no tool placed: pick one from the palette first")]
    NoPendingTool,
    /// A strategy index out of range.
    #[error("no strategy {0}")]
    NoStrategy(usize),
    /// Every operation id up to [`MAX_NEXT_OP_ID`] is used.
    #[error("the plan has used every operation id (up to {MAX_NEXT_OP_ID})")]
    IdsUsedUp,
}

/// The largest `next_op_id` a plan holds: ids stay exact in every JSON reader
/// (2^53), and a plan file with more is refused when read.
pub const MAX_NEXT_OP_ID: u64 = 1 << 53;

impl Plan {
    /// A plan of `tools` in the trunk, in order; refused when they are more than a
    /// plan holds.
    pub fn from_tools(tools: Vec<Tool>) -> Result<Plan, PlanError> {
        if tools.len() > MAX_OPS {
            return Err(PlanError::Full);
        }
        let next_op_id = tools.len() as u64;
        Ok(Plan {
            ops: tools
                .into_iter()
                .zip(0..)
                .map(|(tool, id)| PlanOp {
                    id,
                    tool,
                    strategy: None,
                })
                .collect(),
            next_op_id,
            ..Plan::default()
        })
    }

    /// The operations' tools in order (what the partition applies).
    pub fn tools(&self) -> Vec<Tool> {
        self.ops.iter().map(|o| o.tool.clone()).collect()
    }

    /// Bits of the operations active in the current view.
    pub fn active_mask(&self) -> u64 {
        self.mask_for(self.active)
    }

    /// Bits of the operations active in the view of `strategy`.
    pub fn mask_for(&self, strategy: Option<usize>) -> u64 {
        self.ops
            .iter()
            .enumerate()
            .filter(|(_, o)| o.strategy.is_none() || o.strategy == strategy)
            .fold(0, |m, (k, _)| m | 1 << k)
    }

    /// The view's region of a leaf code.
    pub fn key(&self, code: u64) -> u64 {
        code & self.active_mask()
    }

    /// How the region with view key `key` is drawn in the current view.
    pub fn visibility_of(&self, key: u64) -> Visibility {
        self.visibility
            .iter()
            .find(|e| e.strategy == self.active && e.key == key)
            .map_or(Visibility::Shown, |e| e.mode)
    }

    /// Sets how the region with view key `key` is drawn in the current view.
    pub fn set_visibility(&mut self, key: u64, mode: Visibility) {
        let active = self.active;
        self.visibility
            .retain(|e| !(e.strategy == active && e.key == key));
        if mode != Visibility::Shown {
            self.visibility.push(VisibilityEntry {
                strategy: active,
                key,
                mode,
            });
            self.visibility.sort_by_key(|e| (e.strategy, e.key));
        }
    }

    /// The colour given to the region with view key `key` in the current view.
    pub fn color_of(&self, key: u64) -> Option<colors::Rgb> {
        self.colors
            .iter()
            .find(|e| e.strategy == self.active && e.key == key)
            .map(|e| e.color)
    }

    /// Gives the region with view key `key` in the current view a colour (`None`:
    /// back to the palette's).
    pub fn set_color(&mut self, key: u64, color: Option<colors::Rgb>) {
        let active = self.active;
        self.colors
            .retain(|e| !(e.strategy == active && e.key == key));
        if let Some(color) = color {
            self.colors.push(ColorEntry {
                strategy: active,
                key,
                color,
            });
            self.colors.sort_by_key(|e| (e.strategy, e.key));
        }
    }

    /// A region's name in the view: character k is its side of operation k, `x` where
    /// operation k is not active.
    pub fn region_name(&self, key: u64) -> String {
        let mask = self.active_mask();
        (0..self.ops.len())
            .map(|k| match (mask >> k & 1, key >> k & 1) {
                (0, _) => 'x',
                (_, 1) => '1',
                _ => '0',
            })
            .collect()
    }

    /// A region's stable id in the view of `strategy`: for each operation active
    /// there, in order, `o` + its id + `+` (inside) or `-` (outside); `*` when no
    /// operation is active (the whole organ). It survives the removal of other
    /// operations, unlike the key's bit positions. See [`Plan::key_of_region_id`].
    pub fn region_id(&self, strategy: Option<usize>, key: u64) -> String {
        let mask = self.mask_for(strategy);
        let id: String = self
            .ops
            .iter()
            .enumerate()
            .filter(|(k, _)| mask >> k & 1 == 1)
            .map(|(k, o)| format!("o{}{}", o.id, if key >> k & 1 == 1 { '+' } else { '-' }))
            .collect();
        if id.is_empty() {
            "*".into()
        } else {
            id
        }
    }

    /// The view key of the region `id` ([`Plan::region_id`]) in the view of
    /// `strategy`; an error says what is wrong with it (an operation that is not in
    /// the plan or not active in that view, one left out, a malformed id).
    pub fn key_of_region_id(&self, strategy: Option<usize>, id: &str) -> Result<u64, String> {
        let mask = self.mask_for(strategy);
        let mut key = 0u64;
        let mut named = 0u64;
        if id != "*" {
            for part in id.split_inclusive(['+', '-']) {
                let (num, side) = part.split_at(part.len() - 1);
                let op: u64 = num
                    .strip_prefix('o')
                    .filter(|_| side == "+" || side == "-")
                    .and_then(|n| n.parse().ok())
                    .ok_or_else(|| {
                        format!("region id '{id}': expected o<ID>+ or o<ID>- parts, found '{part}'")
                    })?;
                let k = self.ops.iter().position(|o| o.id == op).ok_or_else(|| {
                    format!("region id '{id}': the plan has no operation with id {op}")
                })?;
                if mask >> k & 1 == 0 || named >> k & 1 == 1 {
                    return Err(format!(
                        "region id '{id}': operation {op} is not active in this view or named twice"
                    ));
                }
                named |= 1 << k;
                if side == "+" {
                    key |= 1 << k;
                }
            }
        }
        if named != mask {
            return Err(format!(
                "region id '{id}': it must name every operation active in the view ({})",
                self.region_id(strategy, 0).replace('-', "±")
            ));
        }
        Ok(key)
    }

    /// Moves the pending tool into the plan as the next operation, in the active
    /// strategy.
    pub fn commit_pending(&mut self) -> Result<(), PlanError> {
        if self.ops.len() >= MAX_OPS {
            return Err(PlanError::Full);
        }
        let id = self.next_op_id;
        let next_op_id = id
            .checked_add(1)
            .filter(|&n| n <= MAX_NEXT_OP_ID)
            .ok_or(PlanError::IdsUsedUp)?;
        let tool = self.pending.take().ok_or(PlanError::NoPendingTool)?;
        let bit = 1u64 << self.ops.len();
        let strategy = self.active;
        self.next_op_id = next_op_id;
        self.ops.push(PlanOp { id, tool, strategy });
        // A region split by the new operation keeps its look on both sides, in every
        // view where the operation is active.
        let inherited: Vec<VisibilityEntry> = self
            .visibility
            .iter()
            .filter(|e| strategy.is_none() || e.strategy == strategy)
            .map(|e| VisibilityEntry {
                key: e.key | bit,
                ..*e
            })
            .collect();
        self.visibility.extend(inherited);
        self.visibility.sort_by_key(|e| (e.strategy, e.key));
        Ok(())
    }

    /// Takes the last operation out and makes its tool the pending one (replacing any
    /// pending tool); false when there is none.
    pub fn edit_last(&mut self) -> bool {
        match self.ops.len().checked_sub(1) {
            Some(last) => {
                let tool = self.remove_op(last);
                self.pending = Some(tool);
                true
            }
            None => false,
        }
    }

    /// Removes operation `k` and returns its tool. Its bit leaves every location code:
    /// visibility entries of regions split by it merge back (the entry of its outside
    /// half is kept, as [`Plan::commit_pending`] made both halves inherit it), the
    /// bits above it move down one, and the view switches to the strategy the
    /// operation belonged to, where it was made.
    ///
    /// Panics if `k` is out of range (an invariant of the callers).
    pub fn remove_op(&mut self, k: usize) -> Tool {
        assert!(k < self.ops.len(), "remove_op: no operation {k}");
        let op = self.ops.remove(k);
        let low = (1u64 << k) - 1;
        let drop_bit = |key: u64| (key & low) | (key.checked_shr(k as u32 + 1).unwrap_or(0) << k);
        let mut kept: Vec<VisibilityEntry> = Vec::new();
        for e in &self.visibility {
            if e.key >> k & 1 == 1 {
                continue;
            }
            kept.push(VisibilityEntry {
                key: drop_bit(e.key),
                ..*e
            });
        }
        kept.sort_by_key(|e| (e.strategy, e.key));
        self.visibility = kept;
        // Colours as visibility: the outside half's colour is the merged region's.
        self.colors.retain(|e| e.key >> k & 1 == 0);
        for e in &mut self.colors {
            e.key = drop_bit(e.key);
        }
        self.colors.sort_by_key(|e| (e.strategy, e.key));
        self.active = op.strategy;
        op.tool
    }

    /// Adds a strategy, makes it active and returns its index.
    pub fn new_strategy(&mut self) -> usize {
        let i = self.strategies.len();
        self.strategies.push(Strategy {
            name: format!("Strategy {}", i + 1),
        });
        self.active = Some(i);
        i
    }

    /// Switches the view to `strategy` (`None`: the trunk only).
    pub fn set_active(&mut self, strategy: Option<usize>) -> Result<(), PlanError> {
        if let Some(s) = strategy {
            if s >= self.strategies.len() {
                return Err(PlanError::NoStrategy(s));
            }
        }
        self.active = strategy;
        Ok(())
    }

    /// The view's regions with their figures, grouped from the leaf regions.
    pub fn regions(&self, leaves: &[RegionStats]) -> Vec<ViewRegion> {
        let mask = self.active_mask();
        let mut out: Vec<(u64, usize, KahanSum, KahanSum)> = Vec::new();
        // Leaves come sorted by code; grouping keeps that order within a key.
        let mut keyed: Vec<(u64, &RegionStats)> =
            leaves.iter().map(|r| (r.code & mask, r)).collect();
        keyed.sort_by_key(|(k, r)| (*k, r.code));
        for (key, r) in keyed {
            if out.last().is_none_or(|l| l.0 != key) {
                out.push((key, 0, KahanSum::default(), KahanSum::default()));
            }
            let e = out.last_mut().expect("just pushed");
            e.1 += r.tets;
            e.2.add(r.volume);
            for (&mat, &(_, v)) in &r.materials {
                if mat >= crate::mesh::phantom::MAT_TUMOUR {
                    e.3.add(v);
                }
            }
        }
        out.into_iter()
            .enumerate()
            .map(|(i, (key, tets, v, t))| ViewRegion {
                key,
                name: self.region_name(key),
                tets,
                volume: v.value(),
                tumour_volume: t.value(),
                visibility: self.visibility_of(key),
                color: self
                    .color_of(key)
                    .map_or(colors::region_color(i), |c| c.linear()),
            })
            .collect()
    }
}

/// A region of the current view with its figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewRegion {
    /// Leaf code masked by the active bits.
    pub key: u64,
    /// See [`Plan::region_name`].
    pub name: String,
    /// Tets.
    pub tets: usize,
    /// Volume (mm³).
    pub volume: f64,
    /// Volume of tumour material in it (mm³).
    pub tumour_volume: f64,
    /// How it is drawn.
    pub visibility: Visibility,
    /// Its colour (linear RGBA): the one the surgeon gave it, or the palette's
    /// colour of its place in the view.
    pub color: [f32; 4],
}

/// The volumes table: resected (hidden regions) and remnant (the rest).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Volumes {
    /// Total (mm³).
    pub total: f64,
    /// Hidden regions (mm³).
    pub resected: f64,
    /// The rest (mm³).
    pub remnant: f64,
    /// `remnant / total` in percent.
    pub remnant_percent: f64,
    /// Tumour volume left in the remnant (mm³).
    pub tumour_in_remnant: f64,
}

/// The volumes table of a view's regions.
pub fn volumes(regions: &[ViewRegion]) -> Volumes {
    let (mut total, mut res, mut tum) = (
        KahanSum::default(),
        KahanSum::default(),
        KahanSum::default(),
    );
    for r in regions {
        total.add(r.volume);
        if r.visibility == Visibility::Hidden {
            res.add(r.volume);
        } else {
            tum.add(r.tumour_volume);
        }
    }
    let (total, resected) = (total.value(), res.value());
    let remnant = total - resected;
    Volumes {
        total,
        resected,
        remnant,
        remnant_percent: if total > 0.0 {
            100.0 * remnant / total
        } else {
            0.0
        },
        tumour_in_remnant: tum.value(),
    }
}

/// Undo steps kept; older ones are dropped. A step is a [`Plan`] (tools and
/// visibility, never mesh data), so its size does not depend on the mesh, 1M tets
/// included: about 130 bytes an operation (50 steps of a full plan: 0.43 MB), plus
/// 24 bytes per control point of a grid (a 32 × 32 grid: 25 kB a step). A surface
/// tool's triangles are shared by the steps that place it. Steps keep no prepared
/// surfaces ([`held`]). tests/undo_memory.rs measures all of it.
pub const MAX_UNDO_STEPS: usize = 50;

/// A plan as an undo or redo step keeps it: its surface and grid tools let go of
/// their prepared surfaces (0.36 MB for a 32 × 32 grid, growing with its cells),
/// which the tool rebuilds when the step comes back and is used.
fn held(mut plan: Plan) -> Plan {
    let tools = plan.ops.iter_mut().map(|o| &mut o.tool);
    for t in tools.chain(plan.pending.as_mut()) {
        t.forget_prepared();
    }
    plan
}

/// The plan with undo and redo. Every change goes through [`History::edit`] (one
/// undo step) or, for a drag, [`History::begin_drag`], then
/// [`History::current_mut`] for each motion, then [`History::end_drag`].
#[derive(Clone, Debug, Default)]
pub struct History {
    current: Plan,
    undo: Vec<Plan>,
    redo: Vec<Plan>,
    /// The redo steps set aside while a drag runs: a drag that moves nothing gives
    /// them back.
    drag_redo: Option<Vec<Plan>>,
}

impl History {
    /// A history starting at `plan`.
    pub fn new(plan: Plan) -> History {
        History {
            current: plan,
            ..History::default()
        }
    }

    /// The current plan.
    pub fn plan(&self) -> &Plan {
        &self.current
    }

    /// A history with these undo and redo steps (oldest first; the last redo step is
    /// the next Redo), as [`History::steps`] gives them. Undo steps beyond
    /// [`MAX_UNDO_STEPS`] are dropped, oldest first.
    pub fn from_steps(current: Plan, mut undo: Vec<Plan>, redo: Vec<Plan>) -> History {
        let extra = undo.len().saturating_sub(MAX_UNDO_STEPS);
        undo.drain(..extra);
        History {
            current,
            undo: undo.into_iter().map(held).collect(),
            redo: redo.into_iter().map(held).collect(),
            drag_redo: None,
        }
    }

    /// The current plan, the undo steps and the redo steps, as a settled history
    /// has them: during a drag, the state before it (the drag's own step is not
    /// complete yet).
    pub fn steps(&self) -> (&Plan, &[Plan], &[Plan]) {
        match &self.drag_redo {
            Some(redo) => {
                let (before, undo) = self
                    .undo
                    .split_last()
                    .expect("an open drag has pushed its undo step");
                (before, undo, redo)
            }
            None => (&self.current, &self.undo, &self.redo),
        }
    }

    /// Pushes an undo step, dropping the oldest beyond [`MAX_UNDO_STEPS`].
    fn push_undo(&mut self, plan: Plan) {
        self.undo.push(held(plan));
        if self.undo.len() > MAX_UNDO_STEPS {
            self.undo.remove(0);
        }
    }

    /// Applies `f` as one undoable step (nothing is recorded when it changes nothing
    /// or fails; a failed change leaves the plan as it was).
    pub fn edit<T, E>(&mut self, f: impl FnOnce(&mut Plan) -> Result<T, E>) -> Result<T, E> {
        self.end_drag();
        let mut next = self.current.clone();
        let r = f(&mut next)?;
        if next != self.current {
            let before = std::mem::replace(&mut self.current, next);
            self.push_undo(before);
            self.redo.clear();
        }
        Ok(r)
    }

    /// Changes the current plan without an undo step of its own (the correction a
    /// failed job makes: undo then goes to the step before, not back into the
    /// failure). Returns what `f` returns.
    pub fn amend<T>(&mut self, f: impl FnOnce(&mut Plan) -> T) -> T {
        let r = f(&mut self.current);
        // A correction that lands on the step before (a failed Partition gives the
        // plan back as it was before the click) leaves no Undo that does nothing.
        if self.undo.last() == Some(&self.current) {
            self.undo.pop();
        }
        r
    }

    /// Records the current plan as an undo step before a drag; the redo steps are
    /// set aside until [`History::end_drag`].
    pub fn begin_drag(&mut self) {
        self.end_drag();
        self.push_undo(self.current.clone());
        self.drag_redo = Some(std::mem::take(&mut self.redo));
    }

    /// Whether a drag is open.
    pub fn dragging(&self) -> bool {
        self.drag_redo.is_some()
    }

    /// The current plan for changes not recorded on their own (during a drag).
    pub fn current_mut(&mut self) -> &mut Plan {
        &mut self.current
    }

    /// Ends a drag (nothing when none is open). A drag that changed nothing leaves
    /// no undo step and gives the redo steps back; one that moved the tool keeps its
    /// step and the redo steps are gone, as after any edit.
    pub fn end_drag(&mut self) {
        let Some(redo) = self.drag_redo.take() else {
            return;
        };
        if self.undo.last() == Some(&self.current) {
            self.undo.pop();
            self.redo = redo;
        }
    }

    /// Steps back; false when there is nothing to undo.
    pub fn undo(&mut self) -> bool {
        self.end_drag();
        match self.undo.pop() {
            Some(p) => {
                self.redo
                    .push(held(std::mem::replace(&mut self.current, p)));
                true
            }
            None => false,
        }
    }

    /// Steps forward; false when there is nothing to redo.
    pub fn redo(&mut self) -> bool {
        self.end_drag();
        match self.redo.pop() {
            Some(p) => {
                let before = std::mem::replace(&mut self.current, p);
                self.push_undo(before);
                true
            }
            None => false,
        }
    }

    /// Undo and redo steps held (the redo steps a drag set aside included).
    pub fn depth(&self) -> (usize, usize) {
        let redo = self.redo.len() + self.drag_redo.as_ref().map_or(0, Vec::len);
        (self.undo.len(), redo)
    }

    /// Whether undo / redo would do something.
    pub fn can_undo_redo(&self) -> (bool, bool) {
        let (undo, redo) = self.depth();
        (undo > 0, redo > 0)
    }

    /// Pushes `plan` as the undo step just before the current plan (without
    /// touching redo): a failed job's correction uses it to keep a tool that was
    /// being placed reachable by Undo.
    pub fn insert_undo_step(&mut self, plan: Plan) {
        self.end_drag();
        self.push_undo(plan);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn sphere(r: f64) -> Tool {
        Tool::Sphere {
            center: [0.0; 3],
            radius: r,
        }
    }

    fn leaf(code: u64, volume: f64, tumour: f64) -> RegionStats {
        let mut materials = BTreeMap::new();
        materials.insert(1, (1, volume - tumour));
        if tumour > 0.0 {
            materials.insert(2, (1, tumour));
        }
        RegionStats {
            code,
            tets: 2,
            volume,
            materials,
        }
    }

    /// Trunk plane (bit 0), strategy 0 with two spheres (bits 1, 2), strategy 1 with one.
    fn figure7() -> Plan {
        let mut p = Plan {
            pending: Some(sphere(1.0)),
            ..Plan::default()
        };
        p.commit_pending().unwrap();
        p.new_strategy();
        for r in [2.0, 3.0] {
            p.pending = Some(sphere(r));
            p.commit_pending().unwrap();
        }
        p.new_strategy();
        p.pending = Some(sphere(4.0));
        p.commit_pending().unwrap();
        p
    }

    #[test]
    fn strategies_mask_their_operations() {
        let mut p = figure7();
        assert_eq!(p.active_mask(), 0b1001);
        p.set_active(Some(0)).unwrap();
        assert_eq!(p.active_mask(), 0b0111);
        assert_eq!(p.region_name(0b0101), "101x");
        p.set_active(None).unwrap();
        assert_eq!(p.active_mask(), 0b0001);
        assert_eq!(p.set_active(Some(5)), Err(PlanError::NoStrategy(5)));
    }

    #[test]
    fn regions_group_leaves_and_volumes_follow_visibility() {
        let mut p = figure7();
        p.set_active(Some(1)).unwrap(); // bits 0 and 3
        let leaves = [
            leaf(0b0000, 10.0, 0.0),
            leaf(0b0010, 5.0, 1.0),
            leaf(0b1000, 3.0, 2.0),
            leaf(0b1110, 2.0, 0.5),
        ];
        let regions = p.regions(&leaves);
        let keys: Vec<(u64, f64)> = regions.iter().map(|r| (r.key, r.volume)).collect();
        assert_eq!(keys, vec![(0b0000, 15.0), (0b1000, 5.0)]);
        assert_eq!(regions[1].tumour_volume, 2.5);
        p.set_visibility(0b1000, Visibility::Hidden);
        let v = volumes(&p.regions(&leaves));
        assert_eq!((v.total, v.resected, v.remnant), (20.0, 5.0, 15.0));
        assert_eq!(v.remnant_percent, 75.0);
        assert_eq!(v.tumour_in_remnant, 1.0);
        // Visibility is per view: the other strategy's view is untouched.
        p.set_active(Some(0)).unwrap();
        assert!(p
            .regions(&leaves)
            .iter()
            .all(|r| r.visibility == Visibility::Shown));
        p.set_active(Some(1)).unwrap();
        p.set_visibility(0b1000, Visibility::Shown);
        assert!(p.visibility.is_empty());
    }

    #[test]
    fn a_split_region_keeps_its_visibility_on_both_sides() {
        let mut p = Plan {
            pending: Some(sphere(1.0)),
            ..Plan::default()
        };
        p.commit_pending().unwrap();
        p.set_visibility(0b1, Visibility::Hidden);
        p.pending = Some(sphere(2.0));
        p.commit_pending().unwrap();
        assert_eq!(p.visibility_of(0b01), Visibility::Hidden);
        assert_eq!(p.visibility_of(0b11), Visibility::Hidden);
        assert_eq!(p.visibility_of(0b10), Visibility::Shown);
        // An operation of another strategy leaves this view's entries alone.
        p.new_strategy();
        p.pending = Some(sphere(3.0));
        p.commit_pending().unwrap();
        assert_eq!(p.visibility.len(), 2);
    }

    #[test]
    fn region_colours_follow_the_view_splits_and_removals() {
        let red = colors::Rgb([200, 20, 20]);
        let blue = colors::Rgb([20, 20, 200]);
        let mut p = Plan {
            pending: Some(sphere(1.0)),
            ..Plan::default()
        };
        p.commit_pending().unwrap(); // bit 0
        p.set_color(0b1, Some(red));
        p.set_color(0b0, Some(blue));
        let leaves = [leaf(0b00, 5.0, 0.0), leaf(0b01, 3.0, 0.0)];
        let r = p.regions(&leaves);
        assert_eq!((r[0].color, r[1].color), (blue.linear(), red.linear()));
        // Split by a new operation: the outside halves keep their colours, the
        // inside halves take the palette's colour of their place.
        p.pending = Some(sphere(2.0));
        p.commit_pending().unwrap(); // bit 1
        let leaves = [0b00, 0b01, 0b10, 0b11].map(|c| leaf(c, 1.0, 0.0));
        let r = p.regions(&leaves);
        assert_eq!(r[0].color, blue.linear());
        assert_eq!(r[1].color, red.linear());
        assert_eq!(r[2].color, colors::region_color(2));
        assert_eq!(r[3].color, colors::region_color(3));
        // Another view has colours of its own.
        p.new_strategy();
        assert_eq!(p.color_of(0b01), None);
        p.set_color(0b10, Some(blue));
        p.set_active(None).unwrap();
        assert_eq!(p.color_of(0b01), Some(red));
        assert_eq!(p.color_of(0b10), None);
        // Removing bit 0 merges its halves: the outside half's colour stays.
        p.set_color(0b11, Some(blue));
        p.remove_op(0);
        p.set_active(None).unwrap();
        assert_eq!(p.color_of(0b0), Some(blue), "{:?}", p.colors);
        assert_eq!(p.color_of(0b1), None, "{:?}", p.colors);
        // Back to the palette.
        p.set_color(0b0, None);
        assert_eq!(p.color_of(0b0), None);
        // The strategy's colour moved down with bit 1.
        let kept = [ColorEntry {
            strategy: Some(0),
            key: 0b1,
            color: blue,
        }];
        assert_eq!(p.colors, kept);
    }

    #[test]
    fn removing_an_operation_merges_its_regions_and_shifts_later_bits() {
        let mut p = Plan {
            pending: Some(sphere(1.0)),
            ..Plan::default()
        };
        p.commit_pending().unwrap(); // bit 0
        p.set_visibility(0b1, Visibility::Hidden);
        p.pending = Some(sphere(2.0));
        p.commit_pending().unwrap(); // bit 1: 0b01 and 0b11 hidden
        p.pending = Some(sphere(3.0));
        p.commit_pending().unwrap(); // bit 2
        p.set_visibility(0b100, Visibility::Ghosted);
        assert_eq!(p.remove_op(1), sphere(2.0));
        // Bit 1's halves merge back into one entry; bit 2 became bit 1.
        assert_eq!(p.visibility_of(0b01), Visibility::Hidden);
        assert_eq!(p.visibility_of(0b11), Visibility::Hidden);
        assert_eq!(p.visibility_of(0b10), Visibility::Ghosted);
        assert_eq!(p.visibility_of(0b00), Visibility::Shown);
        assert_eq!(p.visibility.len(), 3, "{:?}", p.visibility);
        // The last of 64 operations: no shift overflows.
        let mut full = Plan::from_tools(vec![sphere(1.0); MAX_OPS]).unwrap();
        full.set_visibility(1 << 63, Visibility::Hidden);
        full.remove_op(MAX_OPS - 1);
        assert!(full.visibility.is_empty());
        assert_eq!(
            Plan::from_tools(vec![sphere(1.0); MAX_OPS + 1]),
            Err(PlanError::Full)
        );
    }

    #[test]
    fn the_last_operation_id_is_refused_not_overflowed() {
        for next in [MAX_NEXT_OP_ID, u64::MAX] {
            let mut p = Plan {
                next_op_id: next,
                pending: Some(sphere(1.0)),
                ..Plan::default()
            };
            assert_eq!(p.commit_pending(), Err(PlanError::IdsUsedUp));
            assert!(p.ops.is_empty() && p.pending.is_some(), "nothing changed");
        }
        let mut p = Plan {
            next_op_id: MAX_NEXT_OP_ID - 1,
            pending: Some(sphere(1.0)),
            ..Plan::default()
        };
        p.commit_pending().unwrap();
        assert_eq!(
            (p.ops[0].id, p.next_op_id),
            (MAX_NEXT_OP_ID - 1, MAX_NEXT_OP_ID)
        );
    }

    #[test]
    fn a_drag_that_moves_nothing_keeps_redo() {
        let mut h = History::new(Plan::default());
        h.edit(|p| {
            p.pending = Some(sphere(1.0));
            Ok::<_, PlanError>(())
        })
        .unwrap();
        assert!(h.undo());
        assert!(h.redo());
        assert!(h.undo());
        h.edit(|p| {
            p.pending = Some(sphere(2.0));
            Ok::<_, PlanError>(())
        })
        .unwrap();
        assert!(h.undo());
        assert_eq!(h.depth(), (0, 1));
        h.begin_drag();
        h.end_drag();
        assert_eq!(h.depth(), (0, 1), "a tap keeps redo");
        h.begin_drag();
        h.current_mut().pending = Some(sphere(3.0));
        h.end_drag();
        assert_eq!(h.depth(), (1, 0), "a move is a step and clears redo");
    }

    #[test]
    fn undo_redo_and_failed_edits() {
        let mut h = History::new(Plan::default());
        assert_eq!(
            h.edit(|p| p.commit_pending()),
            Err(PlanError::NoPendingTool)
        );
        assert_eq!(h.can_undo_redo(), (false, false));
        h.edit(|p| {
            p.pending = Some(sphere(1.0));
            Ok::<_, PlanError>(())
        })
        .unwrap();
        h.edit(|p| p.commit_pending()).unwrap();
        assert_eq!(h.plan().ops.len(), 1);
        assert!(h.undo());
        assert_eq!(h.plan().ops.len(), 0);
        assert_eq!(
            h.plan().pending,
            Some(sphere(1.0)),
            "undo restores the pending tool"
        );
        assert!(h.redo());
        assert_eq!(h.plan().ops.len(), 1);
        assert!(!h.redo());
        h.edit(|p| {
            assert!(p.edit_last());
            Ok::<_, PlanError>(())
        })
        .unwrap();
        assert_eq!(
            (h.plan().ops.len(), h.plan().pending.clone()),
            (0, Some(sphere(1.0)))
        );
        assert!(h.undo());
        h.begin_drag();
        h.end_drag();
        assert!(h.undo() && h.undo() && !h.undo());
    }
}
