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
}
