//! What the server offers: the tracks in its assets folder that pass `check` (or the
//! shipped tracks compiled into the binary, so one copied file is a whole server), and the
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
    /// The car model it is drawn from (`/cars/NAME.glb`), where the server has it.
    pub model: Option<String>,
}

#[derive(Debug, Default)]
pub struct Catalog {
    pub tracks: Vec<TrackInfo>,
    pub cars: Vec<CarInfo>,
    /// The loaded tracks by name, for the rooms.
    pub track_data: BTreeMap<String, Arc<Track>>,
    /// Their glTF files, for the browsers (`/tracks/NAME.glb`).
    pub track_files: BTreeMap<String, bytes::Bytes>,
    /// The car models by name, for the browsers (`/cars/NAME.glb`).
    pub model_files: BTreeMap<String, bytes::Bytes>,
}

impl Catalog {
    /// The shipped tracks and the built-in cars, from the binary alone.
    pub fn builtin() -> Catalog {
        let mut catalog = Catalog::default();
        for (name, bytes) in sim_core::track::BUILTIN_TRACKS {
            let loaded = sim_core::track::glb::read(name, bytes).map(|(t, _)| t);
            if catalog.offer(name, loaded, name) {
                catalog
                    .track_files
                    .insert(name.to_string(), bytes::Bytes::from_static(bytes));
            }
        }
        catalog.add_builtin_cars();
        catalog
    }

    /// Adds `loaded` as track `name` if it loaded and passes the track check (true); else
    /// says on stderr why `source` is not offered.
    fn offer(&mut self, name: &str, loaded: Result<Track, String>, source: &str) -> bool {
        match loaded {
            Ok(track) if sim_core::track::check::check(&track).is_empty() => {
                self.add_track(name.to_string(), track);
                true
            }
            Ok(_) => {
                eprintln!("warning: {source} fails the track check; not offered");
                false
            }
            Err(e) => {
                eprintln!("warning: {source}: {e}; not offered");
                false
            }
        }
    }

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
            let bytes = std::fs::read(path).map_err(|e| e.to_string());
            let loaded = bytes
                .clone()
                .and_then(|bytes| sim_core::track::glb::read(&name, &bytes).map(|(t, _)| t));
            if catalog.offer(&name, loaded, &path.display().to_string())
                && let Ok(bytes) = bytes
            {
                catalog.track_files.insert(name, bytes::Bytes::from(bytes));
            }
        }
        catalog.add_builtin_cars();
        catalog
    }

    /// The cars compiled into sim-core (the seed's 917 and the hatchback), and their
    /// models.
    pub fn add_builtin_cars(&mut self) {
        for (name, bytes) in sim_core::model::BUILTIN_MODELS {
            self.model_files
                .insert(name.to_string(), bytes::Bytes::from_static(bytes));
        }
        let source = sim_core::blueprint::builtin_source();
        for (name, path) in sim_core::blueprint::BUILTIN_CARS {
            if let Ok(loaded) = sim_core::blueprint::load_assembly(&source, path) {
                let model = loaded
                    .assembly
                    .model
                    .filter(|m| self.model_files.contains_key(m));
                self.cars.push(CarInfo {
                    name: name.to_string(),
                    blueprint: loaded.assembly.name,
                    model,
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

    /// Track `name` and its file's digest ([`sim_core::track::file_digest`]): a replay of
    /// it names it by both.
    pub fn track_with_digest(&self, name: &str) -> Option<(Arc<Track>, u64)> {
        let track = self.track_data.get(name)?;
        let file = self.track_files.get(name)?;
        Some((track.clone(), sim_core::track::file_digest(file)))
    }

    pub fn track(&self, name: &str) -> Option<&TrackInfo> {
        self.tracks.iter().find(|t| t.name == name)
    }

    pub fn has_car(&self, name: &str) -> bool {
        self.cars.iter().any(|c| c.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_binary_alone_offers_the_shipped_tracks_as_the_folder_does() {
        let builtin = Catalog::builtin();
        let folder = Catalog::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/tracks"
        )));
        let names = |c: &Catalog| c.tracks.iter().map(|t| t.name.clone()).collect::<Vec<_>>();
        assert_eq!(names(&builtin), ["long_road", "proving_ground", "ring"]);
        assert_eq!(names(&builtin), names(&folder));
        assert_eq!(builtin.track("ring").unwrap().grid_slots, 64);
        assert_eq!(builtin.cars.len(), 2);
        // Each built-in car has its model, and the model fits its blueprint.
        for car in &builtin.cars {
            let model = car.model.as_deref().expect("a model");
            let read = sim_core::model::read(model, &builtin.model_files[model]).unwrap();
            let vehicle = sim_core::vehicle::Vehicle::of_assembly(
                &sim_core::blueprint::builtin_car(&car.name).unwrap(),
            );
            assert_eq!(
                sim_core::model::check(&read, &vehicle),
                Vec::<String>::new(),
                "{model}"
            );
        }
        // Both keep the files for the browsers, byte for byte.
        assert_eq!(
            builtin.track_files.keys().collect::<Vec<_>>(),
            folder.track_files.keys().collect::<Vec<_>>()
        );
        assert_eq!(builtin.track_files["ring"], folder.track_files["ring"]);
    }
}
