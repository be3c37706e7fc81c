//! Tracks: glTF in and out, validation, and cars driving on the loaded meshes.

use glam::DVec3;
use sim_core::blueprint::{builtin_source, load_assembly};
use sim_core::input::DriverInput;
use sim_core::track::check::check;
use sim_core::track::{StartSlot, SurfaceKind, SurfaceMesh, Track, authoring, glb};
use sim_core::world::{Spawn, World};
use sim_core::world_space::WorldPosition;

/// A grid of quads over x in `xs`, y in `ys` (10 m cells) at height 0.
fn patch(surface: SurfaceKind, xs: (f64, f64), ys: (f64, f64)) -> SurfaceMesh {
    let (nx, ny) = (
        ((xs.1 - xs.0) / 10.0).ceil() as u32,
        ((ys.1 - ys.0) / 10.0).ceil() as u32,
    );
    let mut vertices = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            let x = xs.0 + (xs.1 - xs.0) * i as f64 / nx as f64;
            let y = ys.0 + (ys.1 - ys.0) * j as f64 / ny as f64;
            vertices.push(DVec3::new(x, y, 0.0));
        }
    }
    let mut triangles = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let a = j * (nx + 1) + i;
            let (b, c, d) = (a + 1, a + nx + 1, a + nx + 2);
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    SurfaceMesh {
        surface,
        vertices,
        triangles,
    }
}

/// A 400 m straight: 12 m of asphalt with grass either side, a thin closed drive line down
/// its middle, two grid slots facing north, and a sky.
fn straight() -> Track {
    let mut grass = patch(SurfaceKind::Grass, (-40.0, -6.0), (-50.0, 350.0));
    let right = patch(SurfaceKind::Grass, (6.0, 40.0), (-50.0, 350.0));
    let base = grass.vertices.len() as u32;
    grass.vertices.extend(right.vertices);
    grass
        .triangles
        .extend(right.triangles.iter().map(|t| t.map(|i| i + base)));
    Track {
        drive_line: vec![
            DVec3::new(0.0, 5.0, 0.0),
            DVec3::new(0.0, 300.0, 0.0),
            DVec3::new(3.0, 300.0, 0.0),
            DVec3::new(3.0, 5.0, 0.0),
        ],
        drive_line_closed: true,
        start_slots: vec![
            StartSlot {
                position: DVec3::new(0.0, 0.0, 0.0),
                heading: 0.0,
            },
            StartSlot {
                position: DVec3::new(0.0, -10.0, 0.0),
                heading: 0.0,
            },
        ],
        has_sky: true,
        meshes: vec![
            patch(SurfaceKind::Asphalt, (-6.0, 6.0), (-50.0, 350.0)),
            grass,
        ],
    }
}

#[test]
fn a_written_track_reads_back_the_same() {
    let track = straight();
    let bytes = authoring::glb::write(&track);
    assert_eq!(&bytes[..4], b"glTF");
    let (read, warnings) = glb::read("straight.glb", &bytes).expect("reads");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(read.drive_line, track.drive_line);
    assert!(read.drive_line_closed && read.has_sky);
    assert_eq!(read.meshes, track.meshes);
    for (a, b) in read.start_slots.iter().zip(&track.start_slots) {
        assert!((a.position - b.position).length() < 1e-6);
        assert!(
            (a.heading - b.heading).abs() < 1e-5,
            "{} vs {}",
            a.heading,
            b.heading
        );
    }
    assert!(check(&read).is_empty(), "{:?}", check(&read));
}

#[test]
fn start_slot_headings_survive_the_gltf_axes() {
    let mut track = straight();
    track.start_slots = [0.0f32, 1.0, -2.5, 3.0]
        .iter()
        .map(|&h| StartSlot {
            position: DVec3::ZERO,
            heading: h,
        })
        .collect();
    let (read, _) = glb::read("t.glb", &authoring::glb::write(&track)).unwrap();
    for (a, b) in read.start_slots.iter().zip(&track.start_slots) {
        let d = (a.heading - b.heading).rem_euclid(std::f32::consts::TAU);
        assert!(
            !(1e-4..=std::f32::consts::TAU - 1e-4).contains(&d),
            "{} vs {}",
            a.heading,
            b.heading
        );
    }
}

#[test]
fn broken_tracks_get_clear_errors() {
    let expect = |track: Track, words: &str| {
        let problems = check(&track);
        assert!(
            problems.iter().any(|p| p.contains(words)),
            "expected `{words}` in {problems:?}"
        );
    };
    expect(
        Track {
            drive_line: vec![],
            ..straight()
        },
        "no `DriveLine`",
    );
    expect(
        Track {
            drive_line_closed: false,
            ..straight()
        },
        "`DriveLine` is open",
    );
    expect(
        Track {
            start_slots: vec![],
            ..straight()
        },
        "no start slots",
    );
    expect(
        Track {
            has_sky: false,
            ..straight()
        },
        "no `Sky`",
    );
    let mut off_road = straight();
    off_road.start_slots[1].position = DVec3::new(20.0, 0.0, 0.0); // on the grass
    expect(
        off_road,
        "`startpos01` at (20.0, 0.0, 0.0) is not on the road",
    );
    let mut degenerate = straight();
    degenerate.meshes[0].triangles.push([0, 0, 1]);
    expect(degenerate, "1 degenerate `asphalt` triangle");
}

#[test]
fn an_open_drive_line_in_the_file_is_reported_as_open() {
    // Same bytes with the DriveLine primitive's mode turned from LINE_LOOP (2) to
    // LINE_STRIP (3): the JSON keeps its length, so the GLB stays valid.
    let mut bytes = authoring::glb::write(&straight());
    let at = bytes
        .windows(8)
        .position(|w| w == b"\"mode\":2")
        .expect("the DriveLine's mode");
    bytes[at + 7] = b'3';
    let (read, warnings) = glb::read("open.glb", &bytes).expect("still a glTF");
    assert!(!read.drive_line_closed);
    assert!(warnings.iter().any(|w| w.contains("not a LINE_LOOP")));
    assert!(check(&read).iter().any(|p| p.contains("open")));
}

#[test]
fn garbage_is_an_error_naming_the_file() {
    let err = glb::read("junk.glb", b"not a gltf at all").unwrap_err();
    assert!(err.starts_with("junk.glb: "), "{err}");
    let bytes = authoring::glb::write(&straight());
    for cut in [0, 11, 20, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            glb::read("cut.glb", &bytes[..cut]).is_err(),
            "a file cut at {cut} bytes"
        );
    }
}

fn world_on(track: &Track) -> World {
    let mut world = World::new(WorldPosition::from_world(track.start_slots[0].position).cell);
    let colliders = world.add_track(track).expect("meshes build");
    // 400 m of road in 256 m chunks: asphalt and grass each span three chunks.
    assert!(colliders >= 4, "{colliders} colliders");
    world
}

#[test]
fn a_car_on_the_grid_rests_on_the_road_mesh() {
    let track = straight();
    let hatch = load_assembly(&builtin_source(), "Hatch.xml")
        .unwrap()
        .assembly;
    let mut world = world_on(&track);
    let slot = track.start_slots[0];
    let id = world.spawn(&hatch, Spawn::on_slot(&slot, 0.0));
    for _ in 0..600 {
        world.step();
    }
    let p = world.world_position(id).unwrap();
    // The hatch's body origin rides 0.53 m above the road and stays put.
    assert!((p.z - 0.53).abs() < 0.02, "{p}");
    assert!((p - slot.position).truncate().length() < 0.01, "{p}");
}

#[test]
fn grass_stops_a_car_later_than_asphalt() {
    // Locked wheels slide at MySlide · grip: grass's 0.55 makes the stop ~1.8 times longer,
    // less a little for its higher rolling resistance.
    let track = straight();
    let hatch = load_assembly(&builtin_source(), "Hatch.xml")
        .unwrap()
        .assembly;
    let stop = |x: f64| {
        let mut world = world_on(&track);
        let start = DVec3::new(x, 0.0, 0.0);
        let id = world.spawn(
            &hatch,
            Spawn {
                position: WorldPosition::from_world(start),
                heading: 0.0,
                speed: 20.0,
            },
        );
        world.set_input(
            id,
            DriverInput {
                brake: 1.0,
                ..Default::default()
            },
        );
        for _ in 0..120 * 10 {
            world.step();
        }
        (world.world_position(id).unwrap() - start)
            .truncate()
            .length()
    };
    let (asphalt, grass) = (stop(0.0), stop(-20.0));
    let ratio = grass / asphalt;
    assert!(
        (1.4..2.0).contains(&ratio),
        "asphalt {asphalt} m, grass {grass} m: ratio {ratio}"
    );
}

fn source(name: &str) -> authoring::generate::TrackSource {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/tracks");
    let text = std::fs::read_to_string(dir.join(format!("src/{name}.json"))).unwrap();
    authoring::generate::parse(name, &text).unwrap()
}

fn shipped(name: &str) -> (Track, Vec<u8>) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/tracks");
    (
        authoring::generate::build(&source(name)),
        std::fs::read(dir.join(format!("{name}.glb"))).unwrap(),
    )
}

#[test]
fn shipped_tracks_are_valid_and_regenerate_byte_for_byte() {
    for name in ["ring", "proving_ground", "long_road"] {
        let (built, committed) = shipped(name);
        let scenery = authoring::generate::scenery(&source(name), &built);
        assert!(
            authoring::glb::write_with(&built, &scenery) == committed,
            "{name}.glb is stale: run `cargo xtask tracks`"
        );
        let (track, warnings) = glb::read(name, &committed).unwrap();
        assert!(warnings.is_empty(), "{name}: {warnings:?}");
        assert_eq!(check(&track), Vec::<String>::new(), "{name}");
    }
}

#[test]
fn shipped_tracks_have_the_promised_shape() {
    let length = |t: &Track| -> f64 {
        let l = &t.drive_line;
        (0..l.len())
            .map(|i| l[i].distance(l[(i + 1) % l.len()]))
            .sum()
    };
    let (ring, _) = shipped("ring");
    assert!(
        (3000.0..5000.0).contains(&length(&ring)),
        "ring: {} m",
        length(&ring)
    );
    // 16 for a race, 64 for a full server room.
    assert_eq!(ring.start_slots.len(), 64);
    let heights: Vec<f64> = ring.drive_line.iter().map(|p| p.z).collect();
    let climb = heights.iter().cloned().fold(f64::MIN, f64::max)
        - heights.iter().cloned().fold(f64::MAX, f64::min);
    assert!(climb > 10.0, "ring climbs {climb} m");
    assert!(
        ring.meshes.iter().any(|m| m.surface == SurfaceKind::Kerb)
            && ring.meshes.iter().any(|m| m.surface == SurfaceKind::Wall)
    );

    let (pad, _) = shipped("proving_ground");
    let centre = pad.drive_line.iter().sum::<DVec3>() / pad.drive_line.len() as f64;
    assert!(
        pad.drive_line
            .iter()
            .all(|p| (p.distance(centre) - 40.0).abs() < 1e-6),
        "a 40 m circle"
    );

    let (road, _) = shipped("long_road");
    let far = road
        .drive_line
        .iter()
        .map(|p| p.truncate().length())
        .fold(0.0, f64::max);
    assert!(
        far > 10_000.0 && length(&road) > 20_000.0,
        "far end {far} m, {} m long",
        length(&road)
    );
}

#[test]
fn cars_stand_still_on_every_shipped_grid() {
    // Both cars on startpos00 of each track (sloped and cambered on the circuit and the
    // road): static friction must hold them where they settle.
    for name in ["ring", "proving_ground", "long_road"] {
        let (track, _) = shipped(name);
        for car in ["CarAssembly1.xml", "Hatch.xml"] {
            let asm = load_assembly(&builtin_source(), car).unwrap().assembly;
            let slot = track.start_slots[0];
            let mut world = World::on_track(&track).unwrap();
            let id = world.spawn(&asm, Spawn::on_slot(&slot, 0.0));
            for _ in 0..360 {
                world.step();
            }
            let settled = world.world_position(id).unwrap();
            for _ in 0..600 {
                world.step();
            }
            let moved = (world.world_position(id).unwrap() - settled).length();
            assert!(moved < 1e-3, "{car} on {name} moved {moved} m");
            assert!(
                (settled - slot.position).truncate().length() < 0.05,
                "{car} on {name} slid off its slot"
            );
        }
    }
}

#[test]
fn laps_of_the_ring_count_exactly_along_its_drive_line() {
    use sim_core::progress::{DriveLine, LapCounter};
    let (ring, _) = shipped("ring");
    let line = DriveLine::new(ring.drive_line.clone());
    let mut lap = LapCounter::new(&line, ring.start_slots[0].position);
    // From the grid, along the line 2 m to its left, for two laps and a bit: the first
    // knot lies just after the start line, so the third pass over it ends lap 2.
    let knots = &ring.drive_line;
    let mut laps = 0;
    for k in 0..(2 * knots.len() + 10) {
        let (a, b) = (knots[k % knots.len()], knots[(k + 1) % knots.len()]);
        let left = DVec3::new(-(b - a).y, (b - a).x, 0.0).normalize() * 2.0;
        if lap.update(&line, a + left) {
            laps += 1;
        }
    }
    assert_eq!((laps, lap.laps()), (2, 2));
    assert!(
        (lap.distance() - 2.0 * line.length()).abs() < 200.0,
        "{} of {}",
        lap.distance(),
        line.length()
    );
}

/// From the long road's drive line at arc length `s`: brakes at half pedal from 100 km/h, and in a second
/// run steers a little for 1 s from 80 km/h: (braking distance m, distance of the start from
/// the origin m, yaw rate after the steer rad/s).
fn brake_and_turn_on_the_long_road(s: f64) -> (f64, f64, f32) {
    use sim_core::progress::DriveLine;
    let (road, _) = shipped("long_road");
    let line = DriveLine::new(road.drive_line.clone());
    let (p, dir) = line.point_at(s);
    let heading = libm::atan2(-dir.x, dir.y) as f32;
    // Half brake, well short of locking: both cars' full brakes sit near a locking
    // threshold, where a per cent of load decides whether a wheel slides and the distance
    // jumps by several per cent.
    let car = load_assembly(&builtin_source(), "Hatch.xml")
        .unwrap()
        .assembly;
    let spawn = |speed: f32| Spawn {
        position: WorldPosition::from_world(p),
        heading,
        speed,
    };
    let mut world = World::on_track(&road).unwrap();
    let id = world.spawn(&car, spawn(100.0 / 3.6));
    let brake = DriverInput {
        brake: 0.5,
        ..Default::default()
    };
    world.set_input(id, brake);
    let mut last = world.world_position(id).unwrap();
    let mut distance = 0.0;
    for _ in 0..1200 {
        world.step();
        let now = world.world_position(id).unwrap();
        distance += now.distance(last);
        last = now;
    }
    let mut world = World::on_track(&road).unwrap();
    let id = world.spawn(&car, spawn(80.0 / 3.6));
    world.set_input(
        id,
        DriverInput {
            steering: 0.04,
            throttle: 0.3,
            ..Default::default()
        },
    );
    for _ in 0..120 {
        world.step();
    }
    let yaw = world.body_frame(id).unwrap().angvel.z;
    (distance, p.truncate().length(), yaw)
}

#[test]
fn on_the_long_road_a_car_at_the_far_end_brakes_and_corners_as_one_near_the_origin() {
    // Two straight northbound stretches of the same road: 1.5 km and 10.5 km out.
    let (near_d, near_r, near_yaw) = brake_and_turn_on_the_long_road(1500.0);
    let (far_d, far_r, far_yaw) = brake_and_turn_on_the_long_road(10500.0);
    println!(
        "near ({near_r:.0} m out): {near_d:.3} m, {near_yaw:.4} rad/s; far ({far_r:.0} m out): {far_d:.3} m, {far_yaw:.4} rad/s"
    );
    assert!(near_r < 2000.0 && far_r > 10_000.0, "{near_r} m, {far_r} m");
    // The hatch's half brake is 2 x 800 + 2 x 300 N·m at its 0.31 m tyres: 7100 N on the
    // 1150 kg car and its wheels, about 6 m/s², 62 m from 100 km/h with the pedal's first
    // ticks. The grades differ by 0.5 %, 0.05 m/s², which moves the distance by under 1 %.
    assert!((55.0..70.0).contains(&near_d), "{near_d} m");
    assert!(
        (far_d - near_d).abs() < 0.015 * near_d,
        "{far_d} m vs {near_d} m"
    );
    assert!(near_yaw > 0.1, "{near_yaw} rad/s");
    assert!(
        (far_yaw - near_yaw).abs() < 0.02 * near_yaw,
        "{far_yaw} vs {near_yaw} rad/s"
    );
}

/// What lies under a point seen from above.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Under {
    Nothing,
    Ground,
    Wall,
}

/// A track's triangles seen from above, bucketed for point queries.
struct Footprint {
    triangles: Vec<(bool, [DVec3; 3])>,
    /// Indices into `triangles` per BUCKET-metre square, from `origin`.
    buckets: Vec<Vec<u32>>,
    origin: glam::DVec2,
    columns: usize,
    rows: usize,
}

const BUCKET: f64 = 4.0;

impl Footprint {
    fn of(track: &Track) -> Footprint {
        let (lo, hi) = track.bounds().expect("a track with meshes");
        let origin = lo.truncate() - glam::DVec2::splat(BUCKET);
        let columns = ((hi.x - origin.x) / BUCKET) as usize + 2;
        let rows = ((hi.y - origin.y) / BUCKET) as usize + 2;
        let mut triangles = Vec::new();
        for m in &track.meshes {
            for t in &m.triangles {
                triangles.push((
                    m.surface == SurfaceKind::Wall,
                    t.map(|i| m.vertices[i as usize]),
                ));
            }
        }
        let mut buckets = vec![Vec::new(); columns * rows];
        for (n, (_, t)) in triangles.iter().enumerate() {
            let (mut a, mut b) = (t[0].truncate(), t[0].truncate());
            for p in t {
                (a, b) = (a.min(p.truncate()), b.max(p.truncate()));
            }
            let (i0, j0) = (
                ((a.x - origin.x) / BUCKET) as usize,
                ((a.y - origin.y) / BUCKET) as usize,
            );
            let (i1, j1) = (
                ((b.x - origin.x) / BUCKET) as usize,
                ((b.y - origin.y) / BUCKET) as usize,
            );
            for j in j0..=j1 {
                for i in i0..=i1 {
                    buckets[j * columns + i].push(n as u32);
                }
            }
        }
        Footprint {
            triangles,
            buckets,
            origin,
            columns,
            rows,
        }
    }

    /// A wall's top wins over the ground beside it; vertical faces have no footprint.
    fn under(&self, p: glam::DVec2) -> Under {
        let (i, j) = ((p - self.origin) / BUCKET).floor().as_ivec2().into();
        if i < 0 || j < 0 || i as usize >= self.columns || j as usize >= self.rows {
            return Under::Nothing;
        }
        let mut found = Under::Nothing;
        for &n in &self.buckets[j as usize * self.columns + i as usize] {
            let (wall, [a, b, c]) = self.triangles[n as usize];
            let det = (b.y - c.y) * (a.x - c.x) + (c.x - b.x) * (a.y - c.y);
            if det.abs() < 1e-9 {
                continue;
            }
            let l1 = ((b.y - c.y) * (p.x - c.x) + (c.x - b.x) * (p.y - c.y)) / det;
            let l2 = ((c.y - a.y) * (p.x - c.x) + (a.x - c.x) * (p.y - c.y)) / det;
            if l1 >= -1e-9 && l2 >= -1e-9 && 1.0 - l1 - l2 >= -1e-9 {
                if wall {
                    return Under::Wall;
                }
                found = Under::Ground;
            }
        }
        found
    }
}

/// Sampling pitch of the enclosure test, m. Under the walls' 0.5 m thickness: a path of
/// samples one pitch apart along x or y cannot step over a wall without landing on it.
const PITCH: f64 = 0.4;
/// Ground a car that gets over a wall must find beyond the wall's inner face, m: the wall
/// is 0.5 m thick and the generator's narrowest apron 2 m.
const BEYOND_WALL: f64 = 1.6;
/// Every point this close to the drive line has ground under it, m: the long road's half
/// width and run-off (4 + 6 m), the narrowest of the shipped tracks.
const NEAR: f64 = 10.0;

/// Everything a car can reach from the drive line without crossing a wall, sampled every
/// PITCH: it must all be ground, and every wall it meets must have ground BEYOND_WALL
/// past it. Returns the area reached, m², and the first hole found.
fn enclosure(track: &Track) -> (f64, Option<String>) {
    let foot = Footprint::of(track);
    let (lo, hi) = track.bounds().unwrap();
    let origin = lo.truncate() - glam::DVec2::splat(2.0 * PITCH);
    let columns = ((hi.x - origin.x) / PITCH) as i64 + 4;
    let rows = ((hi.y - origin.y) / PITCH) as i64 + 4;
    let centre = |i: i64, j: i64| origin + glam::DVec2::new(i as f64, j as f64) * PITCH;
    // 0: not seen; 1: reached ground; 2: a wall met; 3: ground seen from a wall.
    let mut state = vec![0u8; (columns * rows) as usize];
    let index = |i: i64, j: i64| (j * columns + i) as usize;
    let mut stack: Vec<(i64, i64)> = track
        .drive_line
        .iter()
        .map(|k| {
            let c = (k.truncate() - origin) / PITCH;
            (c.x.round() as i64, c.y.round() as i64)
        })
        .collect();
    let mut walls = Vec::new();
    let mut reached = 0usize;
    while let Some((i, j)) = stack.pop() {
        if i < 0 || j < 0 || i >= columns || j >= rows {
            return (0.0, Some(format!("left the bounds at {}", centre(i, j))));
        }
        if state[index(i, j)] != 0 {
            continue;
        }
        match foot.under(centre(i, j)) {
            Under::Nothing => {
                return (0.0, Some(format!("nothing under {}", centre(i, j))));
            }
            Under::Wall => {
                state[index(i, j)] = 2;
                walls.push((i, j, 0u32));
            }
            Under::Ground => {
                state[index(i, j)] = 1;
                reached += 1;
                stack.extend([(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)]);
            }
        }
    }
    // From every wall met, BEYOND_WALL across: ground or more wall, never nothing.
    let depth = (BEYOND_WALL / PITCH).ceil() as u32;
    let mut queue = std::collections::VecDeque::from(walls);
    while let Some((i, j, d)) = queue.pop_front() {
        if d >= depth {
            continue;
        }
        for (a, b) in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
            if state[index(a, b)] != 0 {
                continue;
            }
            match foot.under(centre(a, b)) {
                Under::Nothing => {
                    return (
                        0.0,
                        Some(format!("nothing beyond the wall at {}", centre(a, b))),
                    );
                }
                Under::Wall => state[index(a, b)] = 2,
                Under::Ground => state[index(a, b)] = 3,
            }
            queue.push_back((a, b, d + 1));
        }
    }
    (reached as f64 * PITCH * PITCH, None)
}

#[test]
fn a_car_on_a_shipped_track_cannot_leave_its_ground_without_crossing_a_wall() {
    // Cars fell off the edge of the proving ground's pad and fell for ever. From the drive
    // line, every point a car can reach without crossing a wall has ground under it (so
    // every point within the run-off of the line does), walls enclose it all round, and
    // past every wall lies ground to land on.
    for name in ["ring", "proving_ground", "long_road"] {
        let (_, committed) = shipped(name);
        let (track, _) = glb::read(name, &committed).unwrap();
        // Ground under every point within NEAR of the line: across it half-way between
        // every two knots, at 12.5 cm, 37.5 cm and on every 25 cm either side. (The knots' cross-sections
        // and the strips' edges are seams where quads meet, T-junctions among them, which
        // the glb's f32 vertices leave micrometres apart.)
        let foot = Footprint::of(&track);
        let knots = &track.drive_line;
        for (k, &a) in knots.iter().enumerate() {
            let b = knots[(k + 1) % knots.len()];
            let across = (b - a).truncate().normalize().perp();
            for n in -40..40 {
                let p = (a + b).truncate() / 2.0 + across * ((n as f64 + 0.5) / 40.0 * NEAR);
                assert_ne!(foot.under(p), Under::Nothing, "{name}: nothing under {p}");
            }
        }
        let (area, hole) = enclosure(&track);
        assert_eq!(hole, None, "{name}");
        println!("{name}: {area:.0} m² inside the walls");
        // The flood covered the road and its run-off, not some corner of them: more than
        // 12 m of width all along the line.
        let length: f64 = (0..knots.len())
            .map(|i| knots[i].distance(knots[(i + 1) % knots.len()]))
            .sum();
        assert!(area > length * 12.0, "{name}: {area} m²");
    }
    // The test sees a way out: the ring without its walls has one.
    let (mut open, _) = shipped("ring");
    open.meshes.retain(|m| m.surface != SurfaceKind::Wall);
    let (_, hole) = enclosure(&open);
    assert!(
        hole.as_ref()
            .is_some_and(|h| h.starts_with("nothing under")),
        "{hole:?}"
    );
}

#[test]
fn the_long_road_has_edge_lines_at_its_lanes_and_a_dashed_centre_line_that_no_tyre_touches() {
    let (road, _) = shipped("long_road");
    let paint: Vec<&SurfaceMesh> = road
        .meshes
        .iter()
        .filter(|m| m.surface == SurfaceKind::Paint)
        .collect();
    assert!(!paint.is_empty(), "the long road is painted");
    // Every painted point, sideways from the nearest drive-line knot (the road's centre):
    // on the centre line (within 6 cm) or on an edge line (3.75 to 3.87 m out).
    let line = &road.drive_line;
    let mut centre = 0;
    let mut edge = 0;
    for m in &paint {
        for v in m.vertices.iter().step_by(97) {
            let k = (0..line.len())
                .min_by(|&i, &j| line[i].distance(*v).total_cmp(&line[j].distance(*v)))
                .unwrap();
            let dir = (line[(k + 1) % line.len()] - line[k])
                .truncate()
                .normalize();
            let off = (v.truncate() - line[k].truncate()).perp_dot(dir).abs();
            if off < 0.07 {
                centre += 1;
            } else {
                assert!((3.74..3.88).contains(&off), "paint {off} m from the centre");
                edge += 1;
            }
        }
    }
    assert!(
        centre > 0 && edge > centre,
        "{centre} centre, {edge} edge points"
    );
    // The world leaves the paint out: as many colliders as without it.
    let mut bare = road.clone();
    bare.meshes.retain(|m| m.surface != SurfaceKind::Paint);
    let colliders = |t: &Track| World::new(glam::IVec3::ZERO).add_track(t).unwrap();
    assert_eq!(colliders(&road), colliders(&bare));
}

#[test]
fn the_long_road_widens_on_its_right_for_a_lay_by_and_nowhere_else() {
    use sim_core::track::check::top_surface_near;
    let (road, _) = shipped("long_road");
    let line = &road.drive_line;
    // What lies 5.5 m right and left of the road's centre (its edge is 4 m out), `d` m
    // along it.
    let beside = |d: f64| {
        let mut run = 0.0;
        let k = (0..line.len() - 1)
            .find(|&k| {
                run += line[k].distance(line[k + 1]);
                run >= d
            })
            .unwrap();
        let dir = (line[k + 1] - line[k]).truncate().normalize();
        let right = DVec3::new(dir.y, -dir.x, 0.0);
        let kind = |p: DVec3| top_surface_near(&road, p).map(|(kind, _)| kind);
        (kind(line[k] + right * 5.5), kind(line[k] - right * 5.5))
    };
    // The first lay-by: 1500 m on, 60 m long after a 20 m taper.
    assert_eq!(
        beside(1540.0),
        (Some(SurfaceKind::Asphalt), Some(SurfaceKind::Grass))
    );
    for d in [1000.0, 1700.0, 5000.0] {
        assert_eq!(
            beside(d),
            (Some(SurfaceKind::Grass), Some(SurfaceKind::Grass)),
            "{d} m"
        );
    }
}

/// The height of `mesh`'s triangles straight over or under `p` (the highest where several
/// are), from triangles bucketed in 16 m cells.
struct Surfaces {
    buckets: std::collections::HashMap<(i64, i64), Vec<[DVec3; 3]>>,
}

impl Surfaces {
    fn new(meshes: &[SurfaceMesh]) -> Surfaces {
        let mut buckets: std::collections::HashMap<(i64, i64), Vec<[DVec3; 3]>> =
            Default::default();
        for m in meshes {
            for t in &m.triangles {
                let p = t.map(|i| m.vertices[i as usize]);
                let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
                for i in (lo.x / 16.0).floor() as i64..=(hi.x / 16.0).floor() as i64 {
                    for j in (lo.y / 16.0).floor() as i64..=(hi.y / 16.0).floor() as i64 {
                        buckets.entry((i, j)).or_default().push(p);
                    }
                }
            }
        }
        Surfaces { buckets }
    }

    /// The lowest track surface straight over or under `p`, if any.
    fn lowest(&self, p: DVec3) -> Option<f64> {
        let key = ((p.x / 16.0).floor() as i64, (p.y / 16.0).floor() as i64);
        self.buckets
            .get(&key)?
            .iter()
            .filter_map(|t| {
                let (a, b, c) = (t[0].truncate(), t[1].truncate(), t[2].truncate());
                let q = p.truncate();
                let d = (b - a).perp_dot(c - a);
                if d.abs() < 1e-9 {
                    return None;
                }
                let u = (q - a).perp_dot(c - a) / d;
                let v = (b - a).perp_dot(q - a) / d;
                (u >= 0.0 && v >= 0.0 && u + v <= 1.0)
                    .then(|| t[0].z + u * (t[1].z - t[0].z) + v * (t[2].z - t[0].z))
            })
            .reduce(f64::min)
    }
}

#[test]
fn the_ring_s_scenery_stands_beyond_its_walls_and_its_terrain_stays_under_the_track() {
    let (ring, bytes) = shipped("ring");
    let scenery = authoring::generate::scenery(&source("ring"), &ring);
    // The simulation reads none of it: the file's track is the generator's.
    let (read, warnings) = glb::read("ring", &bytes).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(read.meshes.len(), ring.meshes.len());
    for (a, b) in read.meshes.iter().zip(&ring.meshes) {
        assert_eq!(a.triangles, b.triangles);
    }
    let t = &scenery.terrain;
    assert!(t.triangles.len() > 4_000, "{}", t.triangles.len());
    // Hills on the horizon: the terrain's edge stands well above the track.
    let top = t.positions.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    assert!(top > 40.0, "the highest hill is {top:.1} m");
    // Trees and tyre stacks: every tree clear of the walls (the drive line is the road's
    // middle: half the road, a kerb, the run-off, the wall, the narrowest apron and the
    // 6 m kept clear beyond it are 28 m); the tyre stacks at the walls (8.2 to 21 m out).
    let knots = &ring.drive_line;
    let nearest = |p: DVec3| {
        knots
            .iter()
            .map(|k| k.truncate().distance(p.truncate()))
            .fold(f64::MAX, f64::min)
    };
    let prop = |name: &str| scenery.instanced.iter().find(|p| p.name == name).unwrap();
    let trees: Vec<_> = ["conifer", "broadleaf"]
        .iter()
        .flat_map(|n| prop(n).instances.iter())
        .collect();
    assert!(trees.len() > 1000, "{} trees", trees.len());
    for tree in &trees {
        let d = nearest(tree.position);
        assert!(d > 26.0, "a tree {d:.1} m from the drive line");
    }
    let tyres = prop("tyres");
    assert!(tyres.instances.len() > 300, "{}", tyres.instances.len());
    for stack in &tyres.instances {
        let d = nearest(stack.position);
        assert!(
            (8.0..23.0).contains(&d),
            "a tyre stack {d:.1} m from the drive line"
        );
    }
    // Every prop has a coarser level with fewer triangles, wanted at a smaller share of the
    // picture.
    for p in &scenery.instanced {
        assert_eq!(p.levels.len(), 2, "{}", p.name);
        assert!(p.levels[1].triangles.len() < p.levels[0].triangles.len() / 2);
        assert!(p.coverage[1] < p.coverage[0]);
    }
}

/// `name`'s terrain, at every vertex and the middle of every triangle, lies at least 10 cm
/// under any track surface over it (so it never shows through or z-fights); returns how
/// many such points lie under the track.
fn terrain_stays_under(name: &str) -> usize {
    let (track, _) = shipped(name);
    let scenery = authoring::generate::scenery(&source(name), &track);
    let surfaces = Surfaces::new(&track.meshes);
    let t = &scenery.terrain;
    let mut under = 0;
    let points = t.positions.iter().copied().chain(
        t.triangles
            .iter()
            .map(|tri| tri.iter().map(|&i| t.positions[i as usize]).sum::<DVec3>() / 3.0),
    );
    for p in points {
        if let Some(z) = surfaces.lowest(p) {
            under += 1;
            assert!(
                p.z < z - 0.1,
                "{name}: terrain at {p} rises to {:.2} m under the track",
                z - p.z
            );
        }
    }
    under
}

#[test]
fn the_terrain_of_every_shipped_track_stays_under_it() {
    for name in ["ring", "proving_ground", "long_road"] {
        let under = terrain_stays_under(name);
        assert!(
            under > 50,
            "{name}: only {under} terrain points under the track"
        );
    }
}
