//! `cargo xtask cars`: regenerates `assets/cars/*.glb` from `assets/cars/src/*.json` (see
//! `sim_core::model::authoring`), each drawn for its built-in car and checked against it.

use crate::Workspace;
use anyhow::{Context, Result, bail};
use sim_core::blueprint::builtin_car;
use sim_core::model::authoring::{self, build};
use sim_core::vehicle::Vehicle;

pub fn run(ws: &Workspace) -> Result<()> {
    for path in ws.sources("assets/cars/src")? {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {name}"))?;
        let src = authoring::parse(&name, &text).map_err(anyhow::Error::msg)?;
        let assembly = builtin_car(&src.car).map_err(anyhow::Error::msg)?;
        let vehicle = Vehicle::of_assembly(&assembly);
        let model = build(&src, &vehicle);
        let bytes = authoring::glb::write(&model);
        // What is written must read back and fit its car, as `hempster check --model` asks.
        let back = sim_core::model::read(&name, &bytes).map_err(anyhow::Error::msg)?;
        let problems = sim_core::model::check(&back, &vehicle);
        if !problems.is_empty() {
            bail!(
                "{name} builds a model that does not fit {}:\n  {}",
                src.car,
                problems.join("\n  ")
            );
        }
        let out = ws
            .root
            .join("assets/cars")
            .join(format!("{}.glb", src.name));
        std::fs::write(&out, &bytes).with_context(|| format!("writing {}", out.display()))?;
        let triangles: usize = model
            .parts
            .iter()
            .flat_map(|p| &p.primitives)
            .map(|p| p.indices.len() / 3)
            .sum();
        let (lo, hi) = model.body_bounds();
        let size = hi - lo;
        println!(
            "{}: {} KiB, {} parts, {} triangles, {:.2} x {:.2} x {:.2} m",
            out.display(),
            bytes.len() / 1024,
            model.parts.len(),
            triangles,
            size.y,
            size.x,
            size.z
        );
    }
    Ok(())
}
