//! `cargo xtask tracks`: regenerates `assets/tracks/*.glb` from `assets/tracks/src/*.json`
//! (see `sim_core::track::authoring::generate`) and validates each result.

use crate::Workspace;
use anyhow::{Context, Result, bail};
use sim_core::track::authoring::{self, generate};
use sim_core::track::check::check;

pub fn run(ws: &Workspace) -> Result<()> {
    for path in ws.sources("assets/tracks/src")? {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {name}"))?;
        let src = generate::parse(&name, &text).map_err(anyhow::Error::msg)?;
        let track = generate::build(&src);
        let problems = check(&track);
        if !problems.is_empty() {
            bail!("{name} builds a broken track:\n  {}", problems.join("\n  "));
        }
        let out = ws
            .root
            .join("assets/tracks")
            .join(format!("{}.glb", src.name));
        let scenery = generate::scenery(&src, &track);
        let bytes = authoring::glb::write_with(&track, &scenery);
        std::fs::write(&out, &bytes).with_context(|| format!("writing {}", out.display()))?;
        let length: f64 = (0..track.drive_line.len())
            .map(|i| {
                track.drive_line[i].distance(track.drive_line[(i + 1) % track.drive_line.len()])
            })
            .sum();
        let triangles: usize = track.meshes.iter().map(|m| m.triangles.len()).sum();
        let instances: usize = scenery.instanced.iter().map(|p| p.instances.len()).sum();
        println!(
            "  scenery: {} terrain and {} prop triangles, {} instances of {} props",
            scenery.terrain.triangles.len(),
            scenery.props.triangles.len(),
            instances,
            scenery.instanced.len()
        );
        println!(
            "{}: {} KiB, drive line {:.2} km, {} start slots, {} triangles",
            out.display(),
            bytes.len() / 1024,
            length / 1000.0,
            track.start_slots.len(),
            triangles
        );
    }
    Ok(())
}
