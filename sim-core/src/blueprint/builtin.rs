//! The blueprints shipped in the repository's `blueprints/` folder, compiled in, so that every
//! build (WASM included) can load the built-in cars without a file system.

use super::source::MemorySource;
use super::{Assembly, load_assembly};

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

/// The short name of the built-in car whose assembly is called `assembly` (`CarAssembly1`
/// is `p917`): its assembly file is named after it.
pub fn builtin_car_name(assembly: &str) -> Option<&'static str> {
    BUILTIN_CARS
        .iter()
        .find(|(_, path)| path.strip_suffix(".xml") == Some(assembly))
        .map(|(name, _)| *name)
}

/// The built-in car called `name` (`p917`, `hatch`), loaded from [`builtin_source`].
pub fn builtin_car(name: &str) -> Result<Assembly, String> {
    let path = BUILTIN_CARS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, p)| *p)
        .ok_or_else(|| {
            let known: Vec<&str> = BUILTIN_CARS.iter().map(|(n, _)| *n).collect();
            format!("no car `{name}` (there are {})", known.join(", "))
        })?;
    load_assembly(&builtin_source(), path)
        .map(|l| l.assembly)
        .map_err(|errors| {
            let lines: Vec<String> = errors.iter().map(ToString::to_string).collect();
            format!("{name}: {}", lines.join("\n"))
        })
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

    #[test]
    fn an_unknown_car_is_an_error_naming_the_known_ones() {
        assert!(builtin_car("hatch").is_ok());
        assert_eq!(
            builtin_car("tractor").unwrap_err(),
            "no car `tractor` (there are p917, hatch)"
        );
    }
}
