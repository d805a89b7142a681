//! The structure part of a frame report as text: the uniform grid's resolution and references,
//! or the top and leaf levels (and the irregular grid's merged cells).

use super::frame::FrameReport;
use crate::backend::Structure;

impl FrameReport {
    /// One line per level of the structure, as `render` and `build` print them.
    pub fn structure_lines(&self) -> Vec<String> {
        let [x, y, z] = self.grid_resolution;
        let capped = if self.cells_capped {
            ", reduced to the cell cap"
        } else {
            ""
        };
        let per_tri = |n: u64| n as f64 / self.triangles.max(1) as f64;
        let (cells, k, refs) = (self.cells, self.density, self.references);
        let top = format!("{x} x {y} x {z} = {cells} cells (density {k}){capped}");
        if self.structure == Structure::Uniform {
            return vec![
                format!("grid        {top}"),
                format!("references  {refs} ({:.2} per triangle)", per_tri(refs)),
            ];
        }
        let mut lines = vec![
            format!("top level   {top}, {refs} references ({:.2} per triangle)", per_tri(refs)),
            format!(
                "leaf level  {} cells (density {} per top-cell reference), {} references ({:.2} per triangle)",
                self.leaf_cells,
                self.leaf_density,
                self.leaf_references,
                per_tri(self.leaf_references)
            ),
        ];
        if self.structure == Structure::Irregular {
            let (n, r, m) = (self.merged_cells, self.merge_rounds, self.merged_references);
            lines.push(format!(
                "cells       {n} after {r} merge rounds, {m} references ({:.2} per triangle)",
                per_tri(m)
            ));
        }
        lines
    }
}
