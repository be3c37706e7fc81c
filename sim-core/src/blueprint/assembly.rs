//! `<Blueprint type="assembly">` (seed appendix 7.5.1): a car file and its wheels, joined on
//! the wheels' `mount`s; and [`check`], which validates a blueprint file of any kind.

use super::car::read_car_text;
use super::diagnostic::Diagnostic;
use super::model::{Assembly, CarBlueprint, WheelAssembly, WheelBlueprint};
use super::source::{BlueprintSource, normalize_path, resolve};
use super::wheel::read_wheel_text;
use super::xml::{Ctx, Kind, kind_of, parse_document, shown};
use std::collections::BTreeMap;

/// Everything read while loading one assembly: the files in load order and their diagnostics.
struct Loader<'s> {
    source: &'s dyn BlueprintSource,
    /// Every file read, in order; diagnostics are sorted by it.
    files: Vec<String>,
    /// Diagnostics of the referenced files (the assembly's own are in its `Ctx`).
    diags: Vec<Diagnostic>,
    /// Wheel files by resolved path: `Some` when usable.
    wheels: BTreeMap<String, Option<WheelBlueprint>>,
}

/// The error for a file that cannot be read at all.
fn unreadable(path: &str) -> Diagnostic {
    Diagnostic::error(
        path,
        1,
        1,
        format!("cannot read the blueprint file `{path}`: there is no such file"),
    )
}

/// The file name without directory and extension: the assembly name when it has none.
fn file_stem(path: &str) -> String {
    let name = path.rsplit('/').next().unwrap_or(path);
    match name.rfind('.') {
        Some(i) if i > 0 => name[..i].to_string(),
        _ => name.to_string(),
    }
}

/// Sorts diagnostics by file (in load order), then line and column.
fn sorted(mut diags: Vec<Diagnostic>, files: &[String]) -> Vec<Diagnostic> {
    let rank = |d: &Diagnostic| {
        files
            .iter()
            .position(|f| *f == d.file)
            .unwrap_or(usize::MAX)
    };
    diags.sort_by_key(|d| (rank(d), d.line, d.column));
    diags
}

/// Loads the assembly at `path` with everything it references. The assembly is `Some` only
/// when no diagnostic is an error.
pub(crate) fn load(
    source: &dyn BlueprintSource,
    path: &str,
) -> (Option<Assembly>, Vec<Diagnostic>) {
    let path = normalize_path(path);
    let Some(text) = source.read(&path) else {
        return (None, vec![unreadable(&path)]);
    };
    let doc = match parse_document(&path, &text) {
        Ok(doc) => doc,
        Err(e) => return (None, vec![e]),
    };
    let mut loader = Loader {
        source,
        files: vec![path.clone()],
        diags: Vec::new(),
        wheels: BTreeMap::new(),
    };
    let mut ctx = Ctx::new(&path, &doc);
    let assembly = loader.assembly(&mut ctx);
    let mut diags = ctx.diags;
    diags.append(&mut loader.diags);
    let diags = sorted(diags, &loader.files);
    let ok = !diags.iter().any(Diagnostic::is_error);
    (assembly.filter(|_| ok), diags)
}

impl Loader<'_> {
    fn assembly(&mut self, ctx: &mut Ctx) -> Option<Assembly> {
        let bp = ctx.blueprint(Kind::Assembly)?;
        if bp.attribute("type") != Some("assembly") {
            ctx.error_at(
                Ctx::at_attr_or_node(bp, "type"),
                "not an assembly: an assembly's <Blueprint> has type=\"assembly\"",
            );
            return None;
        }
        let name = bp
            .attribute("name")
            .map_or_else(|| file_stem(ctx.file), str::to_string);
        let kids = ctx.children(bp, &["Car", "Wheels"]);
        let car_node = ctx.required_child(bp, &kids, "Car");
        let wheels_node = ctx.required_child(bp, &kids, "Wheels");

        // The car: `Some` even with errors (placeholders), to check the mounts against.
        let mut car: Option<CarBlueprint> = None;
        let mut car_ok = false;
        let mut car_file = String::new();
        let mut body = String::new();
        let mut model = None;
        if let Some(node) = car_node {
            ctx.check_attributes(node, &["name", "file", "model"]);
            ctx.children(node, &[]);
            body = ctx.req_str(node, "name").unwrap_or_default().to_owned();
            if let Some(attr) = node.attribute_node("model") {
                let name = attr.value();
                if crate::model::valid_name(name) {
                    model = Some(name.to_string());
                } else {
                    ctx.error_at(
                        Ctx::at_value(&attr),
                        format!(
                            "`model` of <Car> names a car model (`/cars/NAME.glb`): 1 to 64 letters, digits, `_` or `-`, not `{}`",
                            shown(name)
                        ),
                    );
                }
            }
            if let Some(file) = ctx.required_attr(node, "file") {
                match resolve(self.source, ctx.file, file.value()) {
                    Ok((found, text)) => {
                        self.files.push(found.clone());
                        let (parsed, diags) = read_car_text(&found, &text);
                        car_ok = parsed.is_some() && !diags.iter().any(Diagnostic::is_error);
                        self.diags.extend(diags);
                        car = parsed;
                        car_file = found;
                    }
                    Err(tried) => ctx.error_at(
                        Ctx::at_value(&file),
                        format!(
                            "cannot find the car file `{}`; looked for it at: {}",
                            shown(file.value()),
                            tried.join(", ")
                        ),
                    ),
                }
            }
        }

        let wheels_node = wheels_node?;
        ctx.check_attributes(wheels_node, &[]);
        let wheel_nodes = ctx.children(wheels_node, &["Wheel"]);
        if wheel_nodes.is_empty() {
            ctx.error_at(
                Ctx::at_node(wheels_node),
                "<Wheels> has no <Wheel>; a car needs at least one",
            );
        }
        // Mount name -> (wheel name, line of its <Wheel>).
        let mut used: BTreeMap<String, (String, u32)> = BTreeMap::new();
        let mut names: BTreeMap<String, u32> = BTreeMap::new();
        let mut wheels: Vec<WheelAssembly> = Vec::new();
        let mut all_wheels = true;
        for node in wheel_nodes {
            ctx.check_attributes(node, &["name", "file", "mount"]);
            ctx.children(node, &[]);
            let line = ctx.line_of(node);
            let wheel_name = ctx.req_str(node, "name");
            if let Some(n) = wheel_name {
                if let Some(first) = names.get(n) {
                    ctx.warning_at(
                        Ctx::at_attr_or_node(node, "name"),
                        format!(
                            "a second wheel named `{}` (the first is on line {first}); the \
                             renderer finds wheel meshes by name",
                            shown(n)
                        ),
                    );
                } else {
                    names.insert(n.to_string(), line);
                }
            }
            let wheel = match ctx.required_attr(node, "file") {
                Some(file) => self.wheel_file(ctx, &file),
                None => None,
            };
            let suspension = match (ctx.required_attr(node, "mount"), &car) {
                (Some(mount), Some(car)) => {
                    let m = mount.value();
                    match car.suspensions.iter().find(|p| p.name == m) {
                        Some(p) => {
                            if let Some((other, at)) = used.get(m) {
                                ctx.error_at(
                                    Ctx::at_value(&mount),
                                    format!(
                                        "two wheels on one mount: `{}` already carries wheel \
                                         `{}` (line {at})",
                                        shown(m),
                                        shown(other)
                                    ),
                                );
                                None
                            } else {
                                used.insert(
                                    m.to_string(),
                                    (wheel_name.unwrap_or("").to_string(), line),
                                );
                                Some(p.clone())
                            }
                        }
                        None => {
                            // A <Prismatic> without a name (already an error in the car file)
                            // might be the one meant: then say nothing more.
                            if car.suspensions.iter().all(|p| !p.name.is_empty()) {
                                let known: Vec<String> = car
                                    .suspensions
                                    .iter()
                                    .map(|p| format!("`{}`", p.name))
                                    .collect();
                                let known = if known.is_empty() {
                                    "it has none".to_string()
                                } else {
                                    format!("its mounts are {}", known.join(", "))
                                };
                                ctx.error_at(
                                    Ctx::at_value(&mount),
                                    format!(
                                        "unknown mount `{}`: the car `{car_file}` has no \
                                         <Prismatic name=\"{}\">; {known}",
                                        shown(m),
                                        shown(m)
                                    ),
                                );
                            }
                            None
                        }
                    }
                }
                _ => None,
            };
            match (wheel_name, suspension, wheel) {
                (Some(name), Some(suspension), Some(wheel)) => wheels.push(WheelAssembly {
                    name: name.to_string(),
                    suspension,
                    wheel,
                }),
                _ => all_wheels = false,
            }
        }

        let car = car?;
        if car_ok {
            for p in &car.suspensions {
                if !used.contains_key(&p.name) {
                    ctx.warning_at(
                        Ctx::at_node(wheels_node),
                        format!(
                            "the car's mount `{}` carries no wheel of this assembly",
                            shown(&p.name)
                        ),
                    );
                }
            }
            if all_wheels && !wheels.is_empty() && wheels.iter().all(|w| w.suspension.drive <= 0.0)
            {
                ctx.error_at(
                    Ctx::at_node(wheels_node),
                    "no wheel of this assembly is driven: every mount it uses has Drive=\"0\"",
                );
            }
        }
        Some(Assembly {
            name,
            body,
            car,
            wheels,
            model,
        })
    }

    /// Finds, reads and parses (once per file) the wheel file `file` names.
    fn wheel_file(&mut self, ctx: &mut Ctx, file: &roxmltree::Attribute) -> Option<WheelBlueprint> {
        match resolve(self.source, ctx.file, file.value()) {
            Ok((found, text)) => {
                if let Some(cached) = self.wheels.get(&found) {
                    return cached.clone();
                }
                self.files.push(found.clone());
                let (parsed, diags) = read_wheel_text(&found, &text);
                let ok = !diags.iter().any(Diagnostic::is_error);
                self.diags.extend(diags);
                let parsed = parsed.filter(|_| ok);
                self.wheels.insert(found, parsed.clone());
                parsed
            }
            Err(tried) => {
                ctx.error_at(
                    Ctx::at_value(file),
                    format!(
                        "cannot find the wheel file `{}`; looked for it at: {}",
                        shown(file.value()),
                        tried.join(", ")
                    ),
                );
                None
            }
        }
    }
}

/// Validates the blueprint file at `path`, whatever its kind; an assembly with the files it
/// references.
pub(crate) fn check(source: &dyn BlueprintSource, path: &str) -> Vec<Diagnostic> {
    let path = normalize_path(path);
    let Some(text) = source.read(&path) else {
        return vec![unreadable(&path)];
    };
    let doc = match parse_document(&path, &text) {
        Ok(doc) => doc,
        Err(e) => return vec![e],
    };
    match kind_of(&doc) {
        Kind::Assembly => load(source, &path).1,
        Kind::Car => read_car_text(&path, &text).1,
        Kind::Wheel => read_wheel_text(&path, &text).1,
        Kind::Unknown => {
            let mut ctx = Ctx::new(&path, &doc);
            if let Some(bp) = ctx.blueprint(Kind::Unknown) {
                ctx.error_at(
                    Ctx::at_node(bp),
                    "cannot tell what this blueprint is: expected <Blueprint type=\"assembly\">, \
                     a <Blueprint> with a <MyFirstCar> (a car) or one with a <Wheel> and a \
                     <Tyre> (a wheel)",
                );
            }
            ctx.diags
        }
    }
}
