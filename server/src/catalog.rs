//! What the server offers: the tracks in its assets folder that pass `check`, and the
//! built-in cars.

use serde::Serialize;
use sim_core::track::Track;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// A track as the API lists it.
#[derive(Clone, Debug, Serialize)]
pub struct TrackInfo {
    pub name: String,
    pub length_m: f64,
    pub grid_slots: usize,
}

/// A car as the API lists it.
#[derive(Clone, Debug, Serialize)]
pub struct CarInfo {
    pub name: String,
    /// The blueprint's own name (e.g. `CarAssembly1`).
    pub blueprint: String,
}

#[derive(Debug, Default)]
pub struct Catalog {
    pub tracks: Vec<TrackInfo>,
    pub cars: Vec<CarInfo>,
    /// The loaded tracks by name, for the rooms.
    pub track_data: BTreeMap<String, Arc<Track>>,
}

impl Catalog {
    /// Every `*.glb` in `dir` that loads and passes the track check (others are skipped with
    /// a warning on stderr), and the built-in cars.
    pub fn load(dir: &Path) -> Catalog {
        let mut catalog = Catalog::default();
        let mut files: Vec<_> = std::fs::read_dir(dir)
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        files.sort();
        for path in files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "glb"))
        {
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let loaded = std::fs::read(path)
                .map_err(|e| e.to_string())
                .and_then(|bytes| sim_core::track::glb::read(&name, &bytes).map(|(t, _)| t));
            match loaded {
                Ok(track) if sim_core::track::check::check(&track).is_empty() => {
                    catalog.add_track(name, track);
                }
                Ok(_) => eprintln!(
                    "warning: {} fails the track check; not offered",
                    path.display()
                ),
                Err(e) => eprintln!("warning: {}: {e}; not offered", path.display()),
            }
        }
        catalog.add_builtin_cars();
        catalog
    }

    /// The cars compiled into sim-core (the seed's 917 and the hatchback).
    pub fn add_builtin_cars(&mut self) {
        let source = sim_core::blueprint::builtin_source();
        for (name, path) in sim_core::blueprint::BUILTIN_CARS {
            if let Ok(loaded) = sim_core::blueprint::load_assembly(&source, path) {
                self.cars.push(CarInfo {
                    name: name.to_string(),
                    blueprint: loaded.assembly.name,
                });
            }
        }
    }

    pub fn add_track(&mut self, name: String, track: Track) {
        let line = sim_core::progress::DriveLine::new(track.drive_line.clone());
        self.tracks.push(TrackInfo {
            name: name.clone(),
            length_m: line.length(),
            grid_slots: track.start_slots.len(),
        });
        self.track_data.insert(name, Arc::new(track));
    }

    pub fn track(&self, name: &str) -> Option<&TrackInfo> {
        self.tracks.iter().find(|t| t.name == name)
    }

    pub fn has_car(&self, name: &str) -> bool {
        self.cars.iter().any(|c| c.name == name)
    }
}
