//! The union refit stage: every part's matched primitives refitted together
//! against the misfit of their union to the part's grid ([`refine_union`]),
//! the parts in parallel. Parts do not overlap (`parts.rs`), so the union of
//! a part's primitives is all that competes for its grid's voxels.

use super::matching::refine_union;
use super::options::ImportOptions;
use super::state::State;
use crate::error::Result;
use crate::model::Primitive;
use rayon::prelude::*;

/// The stage ([`ImportOptions::refine_union`]).
pub fn run(state: &mut State, opts: &ImportOptions) -> Result<()> {
    let ranges = state.part_ranges();
    let st = &*state;
    let refined: Vec<Vec<Primitive>> = ranges
        .par_iter()
        .enumerate()
        .map(|(part, r)| {
            if r.is_empty() || st.parts[part].fallback {
                return Ok(st.primitives[r.clone()].iter().map(|p| p.primitive).collect());
            }
            let in_grid = st.to_grid(part, r.clone())?;
            refine_union(&in_grid, st.parts[part].grid()?, &opts.matching)?
                .iter()
                .map(|p| st.from_grid(part, p))
                .collect()
        })
        .collect::<Result<_>>()?;
    for (placed, p) in state.primitives.iter_mut().zip(refined.into_iter().flatten()) {
        placed.primitive = p;
    }
    Ok(())
}
