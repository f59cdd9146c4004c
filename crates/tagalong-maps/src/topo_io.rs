//! The topological lane map file (`*.topo.yaml`, documented in docs/maps.md): nodes with
//! string ids, directed `lanes`, and `corridors` as shorthand for one lane each way.
//! Validation is core's [`TopoMap::build`]; this module parses, prefixes the file name, maps
//! core's combined lane index back to the file's `lanes[i]` / `corridors[j]`, and checks
//! that lanes lie on the grid when one is given.

use crate::error::MapError;
use crate::yaml::{self, Obj};
use std::path::Path;
use tagalong_core::{LaneSpec, NodeKind, Point2, TopoError, TopoMap, TopoNode, WalkingSide};

/// Where a lane of the built map came from in the file.
#[derive(Debug, Clone, Copy)]
enum LaneSource {
    Lane(usize),
    /// `corridors[j]`, forward (`between[0]` → `between[1]`) or reverse.
    Corridor(usize, bool),
}

fn parse_kind(s: &str) -> Option<NodeKind> {
    Some(match s {
        "intersection" => NodeKind::Intersection,
        "corner" => NodeKind::Corner,
        "end" => NodeKind::End,
        "waypoint" => NodeKind::Waypoint,
        _ => return None,
    })
}

fn kind_name(k: NodeKind) -> &'static str {
    match k {
        NodeKind::Intersection => "intersection",
        NodeKind::Corner => "corner",
        NodeKind::End => "end",
        NodeKind::Waypoint => "waypoint",
    }
}

fn node_id(obj: &Obj, key: &str) -> Result<String, MapError> {
    let id = obj.str(key)?;
    if id.is_empty() {
        return Err(MapError::field(
            obj.origin,
            obj.field(key),
            "node id must not be empty",
        ));
    }
    Ok(id.to_string())
}

fn width(obj: &Obj) -> Result<f64, MapError> {
    // Range checks (finite, positive) are core's, so the message is the same everywhere.
    obj.f64("width")
}

/// Parse a topological map file's text. `origin` names the file in errors; with `grid`,
/// every lane's walking line must stay on the grid and cross no occupied cell.
pub fn parse_topo_map(
    text: &str,
    origin: &str,
    grid: Option<&tagalong_core::OccupancyGrid>,
) -> Result<TopoMap, MapError> {
    let root = yaml::parse(text, origin)?;
    let top = Obj::new(&root, origin, String::new())?;
    top.deny_unknown(&["walking_side", "nodes", "lanes", "corridors"])?;

    let walking_side = match top.opt_str("walking_side")? {
        None | Some("left") => WalkingSide::Left,
        Some("right") => WalkingSide::Right,
        Some(other) => {
            return Err(MapError::field(
                origin,
                "walking_side",
                format!("must be `left` or `right`, got {other:?}"),
            ))
        }
    };

    let mut nodes = Vec::new();
    for (i, v) in yaml::as_seq(top.req("nodes")?, origin, "nodes")?
        .iter()
        .enumerate()
    {
        let n = Obj::new(v, origin, format!("nodes[{i}]"))?;
        n.deny_unknown(&["id", "x", "y", "kind"])?;
        let name = node_id(&n, "id")?;
        let (x, y) = (n.f64("x")?, n.f64("y")?);
        let kind = match n.opt_str("kind")? {
            None => NodeKind::Waypoint,
            Some(k) => parse_kind(k).ok_or_else(|| {
                MapError::field(
                    origin,
                    n.field("kind"),
                    format!(
                        "unknown node kind {k:?} (expected intersection, corner, end or waypoint)"
                    ),
                )
            })?,
        };
        nodes.push(TopoNode {
            name,
            position: Point2::new(x, y),
            kind,
        });
    }

    let mut lanes = Vec::new();
    let mut sources = Vec::new();
    if let Some(v) = top.get("lanes") {
        for (i, l) in yaml::as_seq(v, origin, "lanes")?.iter().enumerate() {
            let l = Obj::new(l, origin, format!("lanes[{i}]"))?;
            l.deny_unknown(&["from", "to", "width"])?;
            lanes.push(LaneSpec {
                from: node_id(&l, "from")?,
                to: node_id(&l, "to")?,
                width: width(&l)?,
            });
            sources.push(LaneSource::Lane(i));
        }
    }
    if let Some(v) = top.get("corridors") {
        for (j, c) in yaml::as_seq(v, origin, "corridors")?.iter().enumerate() {
            let c = Obj::new(c, origin, format!("corridors[{j}]"))?;
            c.deny_unknown(&["between", "width"])?;
            let between_field = c.field("between");
            let between = yaml::as_seq(c.req("between")?, origin, &between_field)?;
            if between.len() != 2 {
                return Err(MapError::field(
                    origin,
                    between_field,
                    format!("must list exactly two node ids, got {}", between.len()),
                ));
            }
            let mut ends = Vec::with_capacity(2);
            for (k, e) in between.iter().enumerate() {
                let f = format!("{between_field}[{k}]");
                let id = yaml::as_str(e, origin, &f)?;
                if id.is_empty() {
                    return Err(MapError::field(origin, f, "node id must not be empty"));
                }
                ends.push(id.to_string());
            }
            let w = width(&c)?;
            lanes.push(LaneSpec {
                from: ends[0].clone(),
                to: ends[1].clone(),
                width: w,
            });
            sources.push(LaneSource::Corridor(j, false));
            lanes.push(LaneSpec {
                from: ends[1].clone(),
                to: ends[0].clone(),
                width: w,
            });
            sources.push(LaneSource::Corridor(j, true));
        }
    }

    let map = TopoMap::build(walking_side, nodes, lanes, grid).map_err(|e| MapError::Topo {
        origin: origin.to_string(),
        source: remap(e, &sources),
    })?;

    if let Some(grid) = grid {
        for lane in 0..map.lanes.len() {
            let (a, b) = map.lane_line(lane);
            for p in [a, b] {
                if grid.cell_of(p).is_none() {
                    let (w, h) = grid.extent();
                    return Err(MapError::field(
                        origin,
                        source_field(&format!("lanes[{lane}]"), &sources),
                        format!(
                            "lane from {:?} to {:?}: walking-line end ({:.2}, {:.2}) lies outside the grid ({w:.2} × {h:.2} m from ({:.2}, {:.2}))",
                            map.nodes[map.lanes[lane].from].name,
                            map.nodes[map.lanes[lane].to].name,
                            p.x,
                            p.y,
                            grid.origin.x,
                            grid.origin.y
                        ),
                    ));
                }
            }
        }
    }
    Ok(map)
}

/// Rewrite a core field `lanes[k]…` (index into the combined lane list) into the file's own
/// terms: `lanes[i]…` or `corridors[j]…` (`.from`/`.to` become `.between[0]`/`.between[1]`).
fn source_field(field: &str, sources: &[LaneSource]) -> String {
    let Some(rest) = field.strip_prefix("lanes[") else {
        return field.to_string();
    };
    let Some(close) = rest.find(']') else {
        return field.to_string();
    };
    let Ok(k) = rest[..close].parse::<usize>() else {
        return field.to_string();
    };
    let suffix = &rest[close + 1..];
    match sources.get(k) {
        Some(LaneSource::Lane(i)) => format!("lanes[{i}]{suffix}"),
        Some(&LaneSource::Corridor(j, reversed)) => {
            let end = |from: bool| if from != reversed { 0 } else { 1 };
            match suffix {
                ".from" => format!("corridors[{j}].between[{}]", end(true)),
                ".to" => format!("corridors[{j}].between[{}]", end(false)),
                _ => format!("corridors[{j}]{suffix}"),
            }
        }
        None => field.to_string(),
    }
}

fn remap(mut e: TopoError, sources: &[LaneSource]) -> TopoError {
    match &mut e {
        TopoError::UnknownNode { field, .. }
        | TopoError::NonFinite { field, .. }
        | TopoError::OutOfRange { field, .. }
        | TopoError::ZeroLengthLane { field, .. }
        | TopoError::BadWidth { field, .. }
        | TopoError::LaneCrossesWall { field, .. }
        | TopoError::DuplicateLane { field, .. }
        | TopoError::DuplicateNodeId { field, .. } => *field = source_field(field, sources),
        TopoError::Empty => {}
    }
    e
}

/// Read and validate a `*.topo.yaml` file (see [`parse_topo_map`]).
pub fn load_topo_map(
    path: &Path,
    grid: Option<&tagalong_core::OccupancyGrid>,
) -> Result<TopoMap, MapError> {
    let origin = path.display().to_string();
    let text = crate::file::read_to_string_limited(path, crate::file::MAX_TOPO_BYTES).map_err(
        |source| MapError::Read {
            origin: origin.clone(),
            source,
        },
    )?;
    parse_topo_map(&text, &origin, grid)
}

/// Write a map in the file format; `parse_topo_map` reads back an identical map. Trailing
/// pairs of opposite lanes with equal width are written as `corridors`, the rest as `lanes`.
pub fn topo_map_to_string(map: &TopoMap) -> String {
    use std::fmt::Write;
    let is_pair = |k: usize| {
        let (a, b) = (&map.lanes[k], &map.lanes[k + 1]);
        a.from == b.to && a.to == b.from && a.width.to_bits() == b.width.to_bits()
    };
    let mut split = map.lanes.len();
    while split >= 2 && is_pair(split - 2) {
        split -= 2;
    }
    let name = |n: usize| yaml::quote(&map.nodes[n].name);
    let mut s = String::new();
    s.push_str("# tagalong topological lane map (format: docs/maps.md)\n");
    let side = match map.walking_side {
        WalkingSide::Left => "left",
        WalkingSide::Right => "right",
    };
    let _ = writeln!(s, "walking_side: {side}");
    s.push_str("nodes:\n");
    for n in &map.nodes {
        let _ = writeln!(
            s,
            "  - {{ id: {}, x: {}, y: {}, kind: {} }}",
            yaml::quote(&n.name),
            yaml::float(n.position.x),
            yaml::float(n.position.y),
            kind_name(n.kind)
        );
    }
    if split > 0 {
        s.push_str("lanes:\n");
        for l in &map.lanes[..split] {
            let _ = writeln!(
                s,
                "  - {{ from: {}, to: {}, width: {} }}",
                name(l.from),
                name(l.to),
                yaml::float(l.width)
            );
        }
    }
    if split < map.lanes.len() {
        s.push_str("corridors:\n");
        for l in map.lanes[split..].iter().step_by(2) {
            let _ = writeln!(
                s,
                "  - {{ between: [{}, {}], width: {} }}",
                name(l.from),
                name(l.to),
                yaml::float(l.width)
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::{OccupancyState, Pose2};

    const TEXT: &str = "walking_side: left
nodes:
  - { id: J1, x: 10.0, y: 5.0, kind: intersection }
  - { id: C2, x: 20.0, y: 5.0, kind: corner }
  - { id: E3, x: 10.0, y: 15.0, kind: end }
lanes:
  - { from: J1, to: C2, width: 2.2 }
corridors:
  - { between: [J1, E3], width: 2.4 }
";

    fn err(text: &str) -> String {
        parse_topo_map(text, "paper.topo.yaml", None)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn corridors_expand_to_one_lane_each_way() {
        let m = parse_topo_map(TEXT, "t", None).unwrap();
        assert_eq!(m.lanes.len(), 3);
        assert_eq!((m.lanes[1].from, m.lanes[1].to), (0, 2));
        assert_eq!((m.lanes[2].from, m.lanes[2].to), (2, 0));
        assert_eq!(m.nodes[1].kind, NodeKind::Corner);
    }

    #[test]
    fn errors_name_the_field_in_file_terms() {
        assert_eq!(
            err(&TEXT.replace("to: C2", "to: X9")),
            "paper.topo.yaml: lanes[0].to: unknown node id \"X9\""
        );
        assert_eq!(
            err(&TEXT.replace("[J1, E3]", "[J1, E9]")),
            "paper.topo.yaml: corridors[0].between[1]: unknown node id \"E9\""
        );
        assert!(err(&TEXT.replace("width: 2.4", "width: -1"))
            .starts_with("paper.topo.yaml: corridors[0].width:"));
        assert!(err(&TEXT.replace("x: 20.0", "x: abc"))
            .contains("field `nodes[1].x`: must be a number"));
        assert!(err(&TEXT.replace("kind: end", "kind: door")).contains("nodes[2].kind"));
        assert!(err(&TEXT.replace("kind: end", "kind: end, z: 1"))
            .contains("field `nodes[2].z`: unknown field"));
        assert!(err(&TEXT.replace("[J1, E3]", "[J1]")).contains("corridors[0].between"));
        assert!(err(&TEXT.replace("left", "middle")).contains("walking_side"));
        assert!(err(&TEXT.replace("id: C2", "id: J1")).contains("nodes[1].id: duplicate node id"));
        assert!(err("nodes: []").contains("no nodes"));
    }

    #[test]
    fn grid_validation_names_the_lane() {
        // 30 × 20 m free grid with a wall across x = 15 m.
        let mut g =
            tagalong_core::OccupancyGrid::new(300, 200, 0.1, Pose2::IDENTITY, OccupancyState::Free);
        for iy in 0..200 {
            g.set(
                tagalong_core::CellIndex { ix: 150, iy },
                OccupancyState::Occupied,
            );
        }
        let e = parse_topo_map(TEXT, "p.topo.yaml", Some(&g))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("p.topo.yaml: lanes[0]: lane from \"J1\" to \"C2\" crosses a wall"),
            "{e}"
        );
        let small =
            tagalong_core::OccupancyGrid::new(120, 120, 0.1, Pose2::IDENTITY, OccupancyState::Free);
        let e = parse_topo_map(TEXT, "p.topo.yaml", Some(&small))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("field `lanes[0]`") && e.contains("outside the grid"),
            "{e}"
        );
    }

    #[test]
    fn to_string_round_trips() {
        let m = parse_topo_map(TEXT, "t", None).unwrap();
        let s = topo_map_to_string(&m);
        assert!(
            s.contains("corridors:\n  - { between: [J1, E3], width: 2.4 }"),
            "{s}"
        );
        assert_eq!(parse_topo_map(&s, "t2", None).unwrap(), m);
    }
}
