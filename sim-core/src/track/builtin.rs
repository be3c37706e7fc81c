//! The tracks shipped in the repository's `assets/tracks/` folder, compiled in, so that a
//! server binary needs no files beside it and every test reads the same tracks.

use super::{Track, glb};

/// The shipped tracks: name and glTF binary.
pub const BUILTIN_TRACKS: &[(&str, &[u8])] = &[
    (
        "long_road",
        include_bytes!("../../../assets/tracks/long_road.glb"),
    ),
    (
        "proving_ground",
        include_bytes!("../../../assets/tracks/proving_ground.glb"),
    ),
    ("ring", include_bytes!("../../../assets/tracks/ring.glb")),
];

/// The shipped track called `name` (`ring`, `proving_ground`, `long_road`).
pub fn builtin_track(name: &str) -> Result<Track, String> {
    let (_, bytes) = BUILTIN_TRACKS
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| {
            let known: Vec<&str> = BUILTIN_TRACKS.iter().map(|(n, _)| *n).collect();
            format!("no track `{name}` (there are {})", known.join(", "))
        })?;
    glb::read(name, bytes).map(|(track, _)| track)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_track_loads_and_an_unknown_one_is_named() {
        for (name, _) in BUILTIN_TRACKS {
            let track = builtin_track(name).unwrap();
            assert!(!track.start_slots.is_empty(), "{name}");
        }
        assert_eq!(
            builtin_track("monza").unwrap_err(),
            "no track `monza` (there are long_road, proving_ground, ring)"
        );
    }
}
