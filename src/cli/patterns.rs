//! Region-code options (`--hide`, `--ghost`) as `render`, `mirror` and `partition`
//! take them: one `0`, `1` or `x` per operation.

use anyhow::Result;
use resect::partition::region::{code_string, RegionSet};

/// A region-code option (`--hide`, `--ghost`): its name and its patterns.
#[derive(Clone, Copy, Debug)]
pub(super) struct Patterns<'a> {
    /// The option, e.g. `--hide`.
    pub option: &'a str,
    /// Its values.
    pub values: &'a [String],
}

impl Patterns<'_> {
    /// The union of the patterns, each of which must name exactly `ops` operations.
    pub fn parse(&self, ops: usize) -> Result<RegionSet> {
        let mut s = RegionSet::none();
        for p in self.values {
            let one = RegionSet::parse_for_ops(p, ops)
                .map_err(|e| anyhow::anyhow!("{} '{p}': {e}", self.option))?;
            s = s.union(&one);
        }
        Ok(s)
    }

    /// One message per pattern that matches none of the regions `codes` (leaf codes of
    /// a partition with `ops` operations), naming the regions there are.
    pub fn unmatched(&self, codes: &[u64], ops: usize) -> Vec<String> {
        let present = || {
            codes
                .iter()
                .map(|&c| code_string(c, ops))
                .collect::<Vec<_>>()
                .join(", ")
        };
        self.values
            .iter()
            .filter(|p| {
                let set = RegionSet::parse_for_ops(p, ops).unwrap_or_else(|_| RegionSet::none());
                !codes.iter().any(|&c| set.contains(c))
            })
            .map(|p| {
                format!(
                    "{} '{p}' matches no region (the regions are {})",
                    self.option,
                    present()
                )
            })
            .collect()
    }
}

/// The `--hide` and `--ghost` options with these patterns.
pub(super) fn hide_and_ghost<'a>(hide: &'a [String], ghost: &'a [String]) -> [Patterns<'a>; 2] {
    [
        Patterns {
            option: "--hide",
            values: hide,
        },
        Patterns {
            option: "--ghost",
            values: ghost,
        },
    ]
}
