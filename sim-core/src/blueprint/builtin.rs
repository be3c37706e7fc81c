//! The blueprints shipped in the repository's `blueprints/` folder, compiled in, so that every
//! build (WASM included) can load the built-in cars without a file system.

use super::source::MemorySource;

/// The built-in cars: short name and the path of its assembly in [`builtin_source`].
pub const BUILTIN_CARS: &[(&str, &str)] = &[("p917", "CarAssembly1.xml"), ("hatch", "Hatch.xml")];

/// Every file of `blueprints/`, keyed by its path relative to that folder.
const FILES: &[(&str, &str)] = &[
    (
        "CarAssembly1.xml",
        include_str!("../../../blueprints/CarAssembly1.xml"),
    ),
    (
        "Cars/Blueprints/p917.xml",
        include_str!("../../../blueprints/Cars/Blueprints/p917.xml"),
    ),
    (
        "Cars/Blueprints/WheelFront.xml",
        include_str!("../../../blueprints/Cars/Blueprints/WheelFront.xml"),
    ),
    (
        "Cars/Blueprints/WheelRear.xml",
        include_str!("../../../blueprints/Cars/Blueprints/WheelRear.xml"),
    ),
    ("Hatch.xml", include_str!("../../../blueprints/Hatch.xml")),
    (
        "Cars/Blueprints/hatch.xml",
        include_str!("../../../blueprints/Cars/Blueprints/hatch.xml"),
    ),
    (
        "Cars/Blueprints/HatchWheel.xml",
        include_str!("../../../blueprints/Cars/Blueprints/HatchWheel.xml"),
    ),
];

/// A [`MemorySource`] holding every shipped blueprint file (see [`BUILTIN_CARS`]).
pub fn builtin_source() -> MemorySource {
    let mut source = MemorySource::new();
    for (path, text) in FILES {
        source.insert(path, *text);
    }
    source
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_car_names_point_at_built_in_assemblies() {
        let source = builtin_source();
        for (name, path) in BUILTIN_CARS {
            assert!(source.files.contains_key(*path), "{name}: {path}");
        }
    }
}
