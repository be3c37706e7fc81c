//! Car blueprints: the seed's XML format (thesis appendix 7.5) and Hempster's extensions of it.
//!
//! An *assembly* (`<HH><Blueprint type="assembly">`) names a car file (`<Car file>`) and the
//! wheel files of its wheels (`<Wheels><Wheel name file mount>`); each wheel is mounted on the
//! car's `<Suspension><Prismatic>` whose `name` equals its `mount`. A `file` reference is
//! resolved relative to the directory of the file that holds it, then relative to each
//! ancestor of that directory, through a [`BlueprintSource`] (the file system, or memory in
//! WASM; [`builtin_source`] holds the shipped cars). [`load_assembly`] reads all three kinds of
//! file into the [`Assembly`] of [`model`]: every value checked for range, every optional
//! extension filled with its documented default. Problems come back as [`Diagnostic`]s with
//! file, line and column: every error that could be found, not only the first, and warnings
//! (unknown elements and attributes, ignored values) that do not stop a load.
//!
//! The module uses nothing but `std` and `roxmltree`.

pub mod builtin;
pub mod diagnostic;
pub mod model;
pub mod source;

mod assembly;
mod car;
mod wheel;
mod xml;

#[cfg(test)]
mod tests;

pub use builtin::{BUILTIN_CARS, builtin_car, builtin_car_name, builtin_source};
pub use diagnostic::{Diagnostic, Severity};
pub use model::*;
pub use source::{BlueprintSource, FsSource, MemorySource};

/// A loaded assembly and the warnings its files gave.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded {
    pub assembly: Assembly,
    pub warnings: Vec<Diagnostic>,
}

/// Splits diagnostics into `Ok(warnings)` or, when one is an error, `Err(all of them)`.
fn verdict<T>(
    value: Option<T>,
    diags: Vec<Diagnostic>,
    file: &str,
) -> Result<(T, Vec<Diagnostic>), Vec<Diagnostic>> {
    match value {
        Some(v) if !diags.iter().any(Diagnostic::is_error) => Ok((v, diags)),
        _ if diags.iter().any(Diagnostic::is_error) => Err(diags),
        _ => {
            let mut diags = diags;
            diags.push(Diagnostic::error(
                file,
                1,
                1,
                "the blueprint could not be read",
            ));
            Err(diags)
        }
    }
}

/// Loads the assembly at `path` from `source`, with the car and wheel files it references,
/// each `<Wheel mount>` joined to the car's `<Prismatic name>`. On failure returns every
/// diagnostic found (errors and warnings), sorted by file and position.
pub fn load_assembly(source: &dyn BlueprintSource, path: &str) -> Result<Loaded, Vec<Diagnostic>> {
    let (assembly, diags) = assembly::load(source, path);
    verdict(assembly, diags, path).map(|(assembly, warnings)| Loaded { assembly, warnings })
}

/// Validates the blueprint file at `path`, whatever its kind (assembly, car or wheel); an
/// assembly is checked with the files it references. Returns every error and warning; empty
/// means the file is fine.
pub fn check_file(source: &dyn BlueprintSource, path: &str) -> Vec<Diagnostic> {
    assembly::check(source, path)
}

/// Parses one car file's `text` (`file` names it in diagnostics).
pub fn parse_car(
    file: &str,
    text: &str,
) -> Result<(CarBlueprint, Vec<Diagnostic>), Vec<Diagnostic>> {
    let (car, diags) = car::read_car_text(file, text);
    verdict(car, diags, file)
}

/// Parses one wheel file's `text` (`file` names it in diagnostics).
pub fn parse_wheel(
    file: &str,
    text: &str,
) -> Result<(WheelBlueprint, Vec<Diagnostic>), Vec<Diagnostic>> {
    let (wheel, diags) = wheel::read_wheel_text(file, text);
    verdict(wheel, diags, file)
}
