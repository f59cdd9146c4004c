//! Scenarios (paper §IV-C): which world, where the robot and the target start, how the target
//! misbehaves, how many other people walk about, and the sensor and physics settings. Every
//! field has a default, so a scenario file only overrides; unknown fields are errors.

use crate::faults::{FaultKind, FaultSensor, FaultSpec, MAX_FAULTS, MAX_TIME_JUMP_S};
use crate::world::corridor_world;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tagalong_core::{RobotDescription, VelocityLimits};
use tagalong_maps::generator::BuildingParams;
use tagalong_maps::warehouse::WarehouseParams;
use tagalong_maps::World;
use tagalong_sim_sensors::SensorsConfig;

/// Errors from reading, validating or resolving a scenario. Messages name the file (or the
/// `origin` string of in-memory text), the field and the problem.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The text is not valid TOML or does not match the schema.
    #[error("{origin}: {field}: {problem}")]
    Parse {
        origin: String,
        field: String,
        problem: String,
    },
    /// A value is out of its allowed range.
    #[error("{origin}: {field}: {problem}")]
    Invalid {
        origin: String,
        field: String,
        problem: String,
    },
    /// The scenario file could not be read.
    #[error("{path}: cannot read scenario: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// The world could not be built or loaded.
    #[error("{origin}: world: {problem}")]
    World { origin: String, problem: String },
}

/// One simulated trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Short name, also the default file stem.
    pub name: String,
    /// One line for humans.
    pub description: String,
    /// Length of the trial, s. Default 240 (the paper's five trials took 20 min together).
    pub duration_s: f64,
    pub world: WorldRef,
    pub robot: RobotSpec,
    pub target: TargetSpec,
    pub crowd: CrowdSpec,
    pub sensors: SensorsConfig,
    pub physics: PhysicsConfig,
    /// Sensor faults to inject (`[[faults]]`, see [`FaultSpec`]). Default: none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "custom".into(),
            description: String::new(),
            duration_s: 240.0,
            world: WorldRef::default(),
            robot: RobotSpec::default(),
            target: TargetSpec::default(),
            crowd: CrowdSpec::default(),
            sensors: SensorsConfig::default(),
            physics: PhysicsConfig::default(),
            faults: Vec::new(),
        }
    }
}

/// Where the world comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WorldRef {
    /// A world shipped with `tagalong-maps` (`paper`, ...).
    Builtin { name: String },
    /// A map_server YAML and a `*.topo.yaml` (relative paths are taken from the scenario
    /// file's folder by [`Scenario::load`]).
    Files { map_yaml: PathBuf, topo: PathBuf },
    /// A procedural building from `tagalong-maps`' generator.
    Generated { params: BuildingParams },
    /// A SLAM-like warehouse from `tagalong-maps`' warehouse generator (open hall, rack
    /// aisles, noisy walls, unknown rack interiors, a slight rotation).
    Warehouse { params: WarehouseParams },
    /// A single straight corridor with dead ends, built here (m).
    Corridor { length_m: f64, width_m: f64 },
}

impl Default for WorldRef {
    fn default() -> Self {
        WorldRef::Builtin {
            name: "paper".into(),
        }
    }
}

/// The robot (paper §IV-A).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotSpec {
    pub start: RobotStart,
    /// Velocity and acceleration limits the base enforces (v ≤ 0.4 m/s, |ω| ≤ 1.5 rad/s).
    pub limits: VelocityLimits,
    /// Distance between the wheels, m. Default 0.65.
    pub wheelbase_m: f64,
    /// Radius of the circular footprint used for collisions and clearance, m. Default 0.45.
    pub footprint_radius_m: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            start: RobotStart::default(),
            limits: VelocityLimits::default(),
            wheelbase_m: 0.65,
            footprint_radius_m: 0.45,
        }
    }
}

impl RobotSpec {
    /// This robot's body and base as the stack's [`RobotDescription`]: in simulation the
    /// simulated base is the robot the stack drives, so its footprint and limits are stated
    /// once, here.
    pub fn description(&self, control_period_s: f64) -> RobotDescription {
        RobotDescription {
            footprint_radius_m: self.footprint_radius_m,
            limits: self.limits,
            control_period_s,
        }
    }
}

/// Where the robot starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RobotStart {
    /// On the target's lane centre line, `distance_m` behind the target, facing along the lane.
    BehindTarget { distance_m: f64 },
    /// An explicit map-frame pose (m, m, rad).
    Pose { x: f64, y: f64, theta: f64 },
    /// At a topological node, facing `heading_rad`.
    Node { node: String, heading_rad: f64 },
}

impl Default for RobotStart {
    fn default() -> Self {
        RobotStart::BehindTarget { distance_m: 1.5 }
    }
}

/// The tagged person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetSpec {
    /// Node the target's first lane starts at. Default: none = the start of the map's longest
    /// lane.
    pub start_node: Option<String>,
    /// Node the first lane leads to (must be joined to `start_node` by a lane). Default: the
    /// first lane out of `start_node`, or the first node of a scripted route.
    pub toward: Option<String>,
    /// How far along the first lane the target starts, m. Default 2.5.
    pub start_offset_m: f64,
    pub route: Route,
    /// Average cruising pace, m/s. Default 0.3 (slow enough for a 0.4 m/s robot to follow).
    pub pace_mps: f64,
    /// Spread of the per-lane cruising pace, m/s. Default 0.05.
    pub pace_std_mps: f64,
    /// Body radius, m. Default 0.22.
    pub radius_m: f64,
    /// Body height, m. Default 1.75.
    pub height_m: f64,
    pub erratic: ErraticSpec,
}

impl Default for TargetSpec {
    fn default() -> Self {
        Self {
            start_node: None,
            toward: None,
            start_offset_m: 2.5,
            route: Route::Random,
            pace_mps: 0.3,
            pace_std_mps: 0.05,
            radius_m: 0.22,
            height_m: 1.75,
            erratic: ErraticSpec::default(),
        }
    }
}

/// How a person picks lanes at nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Route {
    /// A random outgoing lane at every node, avoiding an immediate U-turn unless at a dead end.
    Random,
    /// Visit these nodes in order (each joined to the previous by a lane), then go random.
    Scripted { nodes: Vec<String> },
}

/// The paper's erratic manoeuvres (§IV-C: abrupt turns around corners, sudden stops, lateral
/// side-to-side walking), plus occasional turn-backs and bursts of speed. Rates are Poisson.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErraticSpec {
    /// Sudden stops per minute of walking. Default 1.5.
    pub stop_rate_per_min: f64,
    /// Mean stop length, s (drawn uniformly in [0.5, 1.5] × mean). Default 3.
    pub stop_duration_s: f64,
    /// Probability that the target weaves side to side along a lane it enters. Default 0.3.
    pub lateral_weave_prob: f64,
    /// Weave amplitude about the walking line, m. Default 0.35.
    pub weave_amplitude_m: f64,
    /// Weave period, s. Default 3.
    pub weave_period_s: f64,
    /// Turn-backs per minute: the target walks back for a while, then resumes. Default 0.3.
    pub turn_back_rate_per_min: f64,
    /// How long a turn-back lasts, s. Default 4.
    pub turn_back_duration_s: f64,
    /// Speed bursts per minute. Default 1.
    pub burst_rate_per_min: f64,
    /// Speed during a burst, m/s. Default 0.6.
    pub burst_speed_mps: f64,
    /// Burst length, s. Default 3.
    pub burst_duration_s: f64,
    /// Probability of turning abruptly at a node (walking into the corner instead of cutting
    /// it). Default 0.5.
    pub abrupt_turn_prob: f64,
    /// Probability of a speed burst right after turning at a corner or junction (darting
    /// round the corner, the paper's hardest case). Default 0.5.
    pub corner_burst_prob: f64,
}

impl Default for ErraticSpec {
    fn default() -> Self {
        Self {
            stop_rate_per_min: 1.5,
            stop_duration_s: 3.0,
            lateral_weave_prob: 0.3,
            weave_amplitude_m: 0.35,
            weave_period_s: 3.0,
            turn_back_rate_per_min: 0.3,
            turn_back_duration_s: 4.0,
            burst_rate_per_min: 1.0,
            burst_speed_mps: 0.6,
            burst_duration_s: 3.0,
            abrupt_turn_prob: 0.5,
            corner_burst_prob: 0.5,
        }
    }
}

impl ErraticSpec {
    /// A target that never misbehaves.
    pub fn calm() -> Self {
        Self {
            stop_rate_per_min: 0.0,
            lateral_weave_prob: 0.0,
            turn_back_rate_per_min: 0.0,
            burst_rate_per_min: 0.0,
            abrupt_turn_prob: 0.0,
            corner_burst_prob: 0.0,
            ..Self::default()
        }
    }
}

/// The other people. They spawn on random lanes in both directions within
/// `respawn_radius_m` of the robot, and anyone who strays beyond it is moved to a lane point
/// out of the robot's sight, so a small crowd keeps crossing the robot's neighbourhood.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrowdSpec {
    /// Number of non-target people. Default 0.
    pub count: usize,
    /// Mean preferred walking speed, m/s. Default 1.0.
    pub speed_mean_mps: f64,
    /// Spread of the preferred speed, m/s. Default 0.2.
    pub speed_std_mps: f64,
    /// How many of them dress like the target (appearance look-alikes). Default 0.
    pub lookalikes: usize,
    /// Stops per minute. Default 0.3.
    pub stop_rate_per_min: f64,
    /// Mean stop length, s. Default 4.
    pub stop_duration_s: f64,
    /// Turn-backs (permanent reversal) per minute. Default 0.2.
    pub turn_back_rate_per_min: f64,
    /// Body radius range, m. Default [0.19, 0.25].
    pub radius_m: [f64; 2],
    /// Body height range, m. Default [1.55, 1.90].
    pub height_m: [f64; 2],
    /// Keep people within this distance of the robot, m. Default 14.
    pub respawn_radius_m: f64,
    /// Respawned people appear at least this far from the robot, m. Default 5.
    pub respawn_min_m: f64,
    /// Share of respawns placed on the robot's own lane, 8 m or more behind it and walking
    /// its way, so they overtake the robot and the target (crowd occlusions). Default 0.4.
    pub overtaker_share: f64,
    /// Probability that someone passing between the robot and the target falls in behind the
    /// target for a while (the crowd swallowing the target). Default 0.5.
    pub cut_in_prob: f64,
    /// How long such a cut-in lasts, [min, max] s. Default [1, 5].
    pub cut_in_duration_s: [f64; 2],
    /// Restrict spawning to these lanes, as `[from, to]` node-id pairs. Default: every lane.
    pub spawn_lanes: Vec<[String; 2]>,
}

impl Default for CrowdSpec {
    fn default() -> Self {
        Self {
            count: 0,
            speed_mean_mps: 1.0,
            speed_std_mps: 0.2,
            lookalikes: 0,
            stop_rate_per_min: 0.3,
            stop_duration_s: 4.0,
            turn_back_rate_per_min: 0.2,
            radius_m: [0.19, 0.25],
            height_m: [1.55, 1.90],
            respawn_radius_m: 14.0,
            respawn_min_m: 5.0,
            overtaker_share: 0.4,
            cut_in_prob: 0.5,
            cut_in_duration_s: [1.0, 5.0],
            spawn_lanes: Vec::new(),
        }
    }
}

/// Time step and social-force parameters. The force follows Helbing & Molnár (1995),
/// "Social force model for pedestrian dynamics", Phys. Rev. E 51: a driving term
/// (v⁰e − v)/τ plus exponential repulsions A·exp((r − d)/B) from people, walls and the robot,
/// weighted by the anisotropy λ + (1 − λ)(1 + cos φ)/2. Forces are per unit mass (m/s²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Integration step, s. Default 0.01.
    pub dt_s: f64,
    /// Relaxation time τ of the driving term, s. Default 0.5 (Helbing & Molnár 1995).
    pub relaxation_time_s: f64,
    /// Person–person repulsion strength A, m/s². Default 2.0.
    pub person_repulsion_mps2: f64,
    /// Person–person repulsion range B, m. Default 0.3.
    pub person_range_m: f64,
    /// Anisotropy λ: weight of interactions behind a person. Default 0.35.
    pub anisotropy: f64,
    /// Wall repulsion strength, m/s². Default 5.0.
    pub wall_repulsion_mps2: f64,
    /// Wall repulsion range, m. Default 0.12.
    pub wall_range_m: f64,
    /// Robot repulsion strength, m/s². Default 4.0.
    pub robot_repulsion_mps2: f64,
    /// Robot repulsion range, m. Default 0.35.
    pub robot_range_m: f64,
    /// How far ahead people foresee meeting the robot, s: each extrapolates the robot's and
    /// their own velocity to the closest approach within this horizon. 0 disables the
    /// anticipation (only the radial repulsion is left). Default 2.0.
    pub robot_anticipation_s: f64,
    /// The gap to the robot's footprint a person wants at that closest approach, m.
    /// Default 0.4.
    pub robot_passing_gap_m: f64,
    /// Strength of the anticipated give-way, m/s²: a sidestep across the relative velocity
    /// (to the side the person already passes on, else to their right), and half of it
    /// slowing down, scaled by how deep the foreseen gap falls short and how soon.
    /// Default 3.0.
    pub robot_give_way_mps2: f64,
    /// Body contact stiffness (pushes overlapping bodies apart), 1/s². Default 60.
    pub contact_stiffness: f64,
    /// People ignore others farther than this, m. Default 4.
    pub interaction_radius_m: f64,
    /// Distance ahead on the walking line a person steers to, m. Default 1.2.
    pub lookahead_m: f64,
    /// Rate at which the target's observability is evaluated, Hz. Default 20.
    pub observability_rate_hz: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.01,
            relaxation_time_s: 0.5,
            person_repulsion_mps2: 2.0,
            person_range_m: 0.3,
            anisotropy: 0.35,
            wall_repulsion_mps2: 5.0,
            wall_range_m: 0.12,
            robot_repulsion_mps2: 4.0,
            robot_range_m: 0.35,
            robot_anticipation_s: 2.0,
            robot_passing_gap_m: 0.4,
            robot_give_way_mps2: 3.0,
            contact_stiffness: 60.0,
            interaction_radius_m: 4.0,
            lookahead_m: 1.2,
            observability_rate_hz: 20.0,
        }
    }
}

/// The cap on every positive parameter that has no tighter range of its own (rates,
/// durations, gains, radii): far beyond any sensible value, small enough that products and
/// sums of a few stay finite.
pub const MAX_PARAMETER: f64 = 1e6;

/// Largest scenario file, bytes (a full scenario is about 3 KB).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Longest trial, s (24 h): the simulator steps `duration_s / dt_s` times.
pub const MAX_DURATION_S: f64 = 86_400.0;

const BUILTIN_NAMES: &[&str] = &[
    "paper-1",
    "paper-4",
    "paper-6",
    "paper-7",
    "paper-11",
    "follow-visible",
    "generated",
    "warehouse-1",
    "warehouse-6",
    "fault-lidar-dropout",
    "fault-lidar-freeze",
    "fault-lidar-time-jump",
    "fault-odometry-nan",
    "fault-camera-freeze",
    "fault-imu-time-jump",
];

/// When the built-in fault scenarios' fault begins and how long it lasts, s: late enough for
/// the robot to be following at speed, short enough to leave time to recover.
pub const BUILTIN_FAULT_WINDOW_S: (f64, f64) = (15.0, 3.0);

impl Scenario {
    /// Names of the built-in scenarios.
    pub fn builtin_names() -> &'static [&'static str] {
        BUILTIN_NAMES
    }

    /// A built-in scenario by name. `paper-N` puts the target among N − 1 others on the
    /// `paper` world (the paper's scene sizes 1, 4, 6, 7 and 11 people, §IV-C).
    pub fn builtin(name: &str) -> Option<Scenario> {
        let paper = |people: usize, lookalikes: usize, description: &str| Scenario {
            name: name.to_string(),
            description: description.to_string(),
            crowd: CrowdSpec {
                count: people - 1,
                lookalikes,
                ..CrowdSpec::default()
            },
            ..Scenario::default()
        };
        let faulty =
            |kind: FaultKind, sensor: FaultSensor, jump_s: f64, description: &str| Scenario {
                duration_s: 60.0,
                faults: vec![FaultSpec {
                    kind,
                    sensor,
                    start_s: BUILTIN_FAULT_WINDOW_S.0,
                    duration_s: BUILTIN_FAULT_WINDOW_S.1,
                    jump_s,
                }],
                ..paper(4, 0, description)
            };
        Some(match name {
            "fault-lidar-dropout" => faulty(
                FaultKind::Dropout,
                FaultSensor::Lidar,
                0.0,
                "paper-4 with the LiDAR silent for 3 s from t = 15 s.",
            ),
            "fault-lidar-freeze" => faulty(
                FaultKind::Freeze,
                FaultSensor::Lidar,
                0.0,
                "paper-4 with the LiDAR driver republishing its last scan for 3 s from t = 15 s.",
            ),
            "fault-lidar-time-jump" => faulty(
                FaultKind::TimeJump,
                FaultSensor::Lidar,
                -2.0,
                "paper-4 with the LiDAR's stamps 2 s in the past for 3 s from t = 15 s.",
            ),
            "fault-odometry-nan" => faulty(
                FaultKind::Nan,
                FaultSensor::Odometry,
                0.0,
                "paper-4 with wheel odometry all NaN for 3 s from t = 15 s.",
            ),
            "fault-camera-freeze" => faulty(
                FaultKind::Freeze,
                FaultSensor::Camera,
                0.0,
                "paper-4 with the camera republishing its last frame for 3 s from t = 15 s.",
            ),
            "fault-imu-time-jump" => faulty(
                FaultKind::TimeJump,
                FaultSensor::Imu,
                2.0,
                "paper-4 with the IMU's stamps 2 s in the future for 3 s from t = 15 s.",
            ),
            "paper-1" => paper(
                1,
                0,
                "The target alone on the paper world, walking erratically.",
            ),
            "paper-4" => paper(4, 0, "The target among 3 other people on the paper world."),
            "paper-6" => paper(6, 1, "The target among 5 other people, one dressed alike."),
            "paper-7" => paper(7, 1, "The target among 6 other people, one dressed alike."),
            "paper-11" => paper(
                11,
                2,
                "The target among 10 other people, two dressed alike.",
            ),
            "follow-visible" => Scenario {
                name: name.to_string(),
                description:
                    "The target walks a long straight corridor at 0.3 m/s, never occluded."
                        .to_string(),
                duration_s: 90.0,
                world: WorldRef::Corridor {
                    length_m: 40.0,
                    width_m: 2.4,
                },
                target: TargetSpec {
                    start_node: Some("W".into()),
                    toward: Some("E".into()),
                    pace_std_mps: 0.0,
                    erratic: ErraticSpec::calm(),
                    ..TargetSpec::default()
                },
                ..Scenario::default()
            },
            "generated" => Scenario {
                name: name.to_string(),
                description: "A procedural building (seeded) with the target among 6 others."
                    .to_string(),
                world: WorldRef::Generated {
                    params: BuildingParams::default(),
                },
                crowd: CrowdSpec {
                    count: 6,
                    lookalikes: 1,
                    ..CrowdSpec::default()
                },
                ..Scenario::default()
            },
            "warehouse-1" | "warehouse-6" => {
                let others = if name == "warehouse-1" { 0 } else { 5 };
                Scenario {
                    name: name.to_string(),
                    description: format!(
                        "A SLAM-like warehouse (open hall, rack aisles, noisy walls) with the \
                         target among {others} others."
                    ),
                    world: WorldRef::Warehouse {
                        params: WarehouseParams::default(),
                    },
                    crowd: CrowdSpec {
                        count: others,
                        lookalikes: usize::from(others > 0),
                        ..CrowdSpec::default()
                    },
                    ..Scenario::default()
                }
            }
            _ => return None,
        })
    }

    /// Parse a scenario from TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            field: e
                .span()
                .map_or_else(|| "(document)".to_string(), |s| field_at(text, s.start)),
            problem: e.message().to_string(),
        })?;
        scenario.validate(origin)?;
        Ok(scenario)
    }

    /// The scenario as TOML (parses back equal with [`Scenario::from_toml_str`]).
    pub fn to_toml_string(&self) -> String {
        self.try_to_toml_string()
            .unwrap_or_else(|e| format!("# cannot serialise scenario: {e}\n"))
    }

    /// [`Scenario::to_toml_string`], or why the scenario cannot be written as TOML.
    pub fn try_to_toml_string(&self) -> Result<String, String> {
        toml::to_string(self).map_err(|e| e.to_string())
    }

    /// Read a scenario file. Relative paths in a `files` world are resolved against the
    /// file's folder.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = tagalong_maps::file::read_to_string_limited(path, MAX_SCENARIO_BYTES).map_err(
            |source| ScenarioError::Io {
                path: path.display().to_string(),
                source,
            },
        )?;
        let origin = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let mut s = Scenario::from_toml_str(&text, &origin)?;
        if let WorldRef::Files { map_yaml, topo } = &mut s.world {
            let dir = path.parent().unwrap_or(Path::new("."));
            if map_yaml.is_relative() {
                *map_yaml = dir.join(&*map_yaml);
            }
            if topo.is_relative() {
                *topo = dir.join(&*topo);
            }
        }
        Ok(s)
    }

    /// Build or load the world this scenario runs in.
    pub fn resolve_world(&self) -> Result<World, ScenarioError> {
        let err = |problem: String| ScenarioError::World {
            origin: self.name.clone(),
            problem,
        };
        match &self.world {
            WorldRef::Builtin { name } => {
                tagalong_maps::builtin_world(name).map_err(|e| err(e.to_string()))
            }
            WorldRef::Files { map_yaml, topo } => {
                tagalong_maps::load_world(map_yaml, topo).map_err(|e| err(e.to_string()))
            }
            WorldRef::Generated { params } => {
                tagalong_maps::generator::generate_building(params).map_err(|e| err(e.to_string()))
            }
            WorldRef::Warehouse { params } => {
                tagalong_maps::warehouse::generate_warehouse(params).map_err(|e| err(e.to_string()))
            }
            WorldRef::Corridor { length_m, width_m } => {
                corridor_world(*length_m, *width_m).map_err(err)
            }
        }
    }

    /// Check ranges; errors name the field in the file's terms.
    pub fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let mut v = Validator {
            origin,
            error: None,
        };
        v.range("duration_s", self.duration_s, 1e-3, MAX_DURATION_S);
        if let WorldRef::Corridor { length_m, width_m } = &self.world {
            v.range("world.length_m", *length_m, 4.0, 1000.0);
            v.range("world.width_m", *width_m, 1.2, 20.0);
        }
        if let WorldRef::Generated { params } = &self.world {
            // Keep generated buildings to a size a simulation run can hold in memory.
            if !(2..=30).contains(&params.cols) {
                v.fail(
                    "world.params.cols",
                    format!("must be in [2, 30], got {}", params.cols),
                );
            }
            if !(1..=30).contains(&params.rows) {
                v.fail(
                    "world.params.rows",
                    format!("must be in [1, 30], got {}", params.rows),
                );
            }
            v.range("world.params.spacing_m", params.spacing_m, 8.0, 15.0);
            v.range(
                "world.params.corridor_width_m",
                params.corridor_width_m[0],
                1.0,
                3.0,
            );
            v.range(
                "world.params.corridor_width_m",
                params.corridor_width_m[1],
                1.0,
                3.0,
            );
            v.range("world.params.resolution", params.resolution, 0.02, 0.2);
        }
        if let WorldRef::Builtin { name } = &self.world {
            if name.is_empty() {
                v.fail("world.name", "must not be empty".into());
            }
        }
        let r = &self.robot;
        match &r.start {
            RobotStart::BehindTarget { distance_m } => {
                v.range("robot.start.distance_m", *distance_m, 0.5, 20.0)
            }
            RobotStart::Pose { x, y, theta } => {
                let far = tagalong_core::MAX_MAP_COORDINATE_M;
                v.range("robot.start.x", *x, -far, far);
                v.range("robot.start.y", *y, -far, far);
                v.range("robot.start.theta", *theta, -100.0, 100.0);
            }
            RobotStart::Node { heading_rad, .. } => {
                v.range("robot.start.heading_rad", *heading_rad, -100.0, 100.0)
            }
        }
        // A base that could do 1e300 m/s would leave the map in one step: keep the limits
        // to what a person-following base can physically do.
        v.range("robot.limits.v_max", r.limits.v_max, 1e-3, 5.0);
        v.range(
            "robot.limits.v_reverse_max",
            r.limits.v_reverse_max,
            0.0,
            5.0,
        );
        v.range("robot.limits.omega_max", r.limits.omega_max, 1e-3, 10.0);
        v.range("robot.limits.accel_v", r.limits.accel_v, 1e-3, 20.0);
        v.range("robot.limits.accel_omega", r.limits.accel_omega, 1e-3, 50.0);
        v.range("robot.wheelbase_m", r.wheelbase_m, 0.05, 5.0);
        v.range("robot.footprint_radius_m", r.footprint_radius_m, 0.05, 2.0);
        let t = &self.target;
        v.non_negative("target.start_offset_m", t.start_offset_m);
        v.range("target.pace_mps", t.pace_mps, 1e-3, 3.0);
        v.non_negative("target.pace_std_mps", t.pace_std_mps);
        v.range("target.radius_m", t.radius_m, 0.05, 1.0);
        v.range("target.height_m", t.height_m, 0.3, 2.5);
        if let Route::Scripted { nodes } = &t.route {
            if nodes.is_empty() {
                v.fail(
                    "target.route.nodes",
                    "a scripted route needs at least one node".into(),
                );
            }
        }
        let e = &t.erratic;
        v.non_negative("target.erratic.stop_rate_per_min", e.stop_rate_per_min);
        v.non_negative("target.erratic.stop_duration_s", e.stop_duration_s);
        v.range(
            "target.erratic.lateral_weave_prob",
            e.lateral_weave_prob,
            0.0,
            1.0,
        );
        v.range(
            "target.erratic.weave_amplitude_m",
            e.weave_amplitude_m,
            0.0,
            2.0,
        );
        v.positive("target.erratic.weave_period_s", e.weave_period_s);
        v.non_negative(
            "target.erratic.turn_back_rate_per_min",
            e.turn_back_rate_per_min,
        );
        v.non_negative(
            "target.erratic.turn_back_duration_s",
            e.turn_back_duration_s,
        );
        v.non_negative("target.erratic.burst_rate_per_min", e.burst_rate_per_min);
        v.range(
            "target.erratic.burst_speed_mps",
            e.burst_speed_mps,
            0.0,
            3.0,
        );
        v.non_negative("target.erratic.burst_duration_s", e.burst_duration_s);
        v.range(
            "target.erratic.abrupt_turn_prob",
            e.abrupt_turn_prob,
            0.0,
            1.0,
        );
        v.range(
            "target.erratic.corner_burst_prob",
            e.corner_burst_prob,
            0.0,
            1.0,
        );
        let c = &self.crowd;
        if c.count > 500 {
            v.fail(
                "crowd.count",
                format!("at most 500 people, got {}", c.count),
            );
        }
        if c.lookalikes > c.count {
            v.fail(
                "crowd.lookalikes",
                format!(
                    "cannot exceed crowd.count ({}), got {}",
                    c.count, c.lookalikes
                ),
            );
        }
        v.range("crowd.speed_mean_mps", c.speed_mean_mps, 1e-3, 3.0);
        v.non_negative("crowd.speed_std_mps", c.speed_std_mps);
        v.non_negative("crowd.stop_rate_per_min", c.stop_rate_per_min);
        v.non_negative("crowd.stop_duration_s", c.stop_duration_s);
        v.non_negative("crowd.turn_back_rate_per_min", c.turn_back_rate_per_min);
        for (field, r, lo, hi) in [
            ("crowd.radius_m", c.radius_m, 0.05, 1.0),
            ("crowd.height_m", c.height_m, 0.3, 2.5),
        ] {
            v.range(field, r[0], lo, hi);
            v.range(field, r[1], lo, hi);
            if r[0] > r[1] {
                v.fail(
                    field,
                    format!(
                        "must be [min, max] with min ≤ max, got [{}, {}]",
                        r[0], r[1]
                    ),
                );
            }
        }
        v.positive("crowd.respawn_radius_m", c.respawn_radius_m);
        v.non_negative("crowd.respawn_min_m", c.respawn_min_m);
        v.range("crowd.overtaker_share", c.overtaker_share, 0.0, 1.0);
        v.range("crowd.cut_in_prob", c.cut_in_prob, 0.0, 1.0);
        let [c0, c1] = c.cut_in_duration_s;
        v.range("crowd.cut_in_duration_s", c0, 0.0, 60.0);
        v.range("crowd.cut_in_duration_s", c1, 0.0, 60.0);
        if c0 > c1 {
            v.fail(
                "crowd.cut_in_duration_s",
                format!("must be [min, max] with min ≤ max, got [{c0}, {c1}]"),
            );
        }
        if c.respawn_min_m >= c.respawn_radius_m {
            v.fail(
                "crowd.respawn_min_m",
                format!(
                    "must be below crowd.respawn_radius_m ({}), got {}",
                    c.respawn_radius_m, c.respawn_min_m
                ),
            );
        }
        let p = &self.physics;
        v.range("physics.dt_s", p.dt_s, 1e-4, 0.1);
        v.positive("physics.relaxation_time_s", p.relaxation_time_s);
        v.non_negative("physics.person_repulsion_mps2", p.person_repulsion_mps2);
        v.positive("physics.person_range_m", p.person_range_m);
        v.range("physics.anisotropy", p.anisotropy, 0.0, 1.0);
        v.non_negative("physics.wall_repulsion_mps2", p.wall_repulsion_mps2);
        v.positive("physics.wall_range_m", p.wall_range_m);
        v.non_negative("physics.robot_repulsion_mps2", p.robot_repulsion_mps2);
        v.positive("physics.robot_range_m", p.robot_range_m);
        v.range(
            "physics.robot_anticipation_s",
            p.robot_anticipation_s,
            0.0,
            10.0,
        );
        v.range(
            "physics.robot_passing_gap_m",
            p.robot_passing_gap_m,
            0.0,
            5.0,
        );
        v.non_negative("physics.robot_give_way_mps2", p.robot_give_way_mps2);
        v.non_negative("physics.contact_stiffness", p.contact_stiffness);
        v.positive("physics.interaction_radius_m", p.interaction_radius_m);
        v.range("physics.lookahead_m", p.lookahead_m, 0.1, 10.0);
        v.range(
            "physics.observability_rate_hz",
            p.observability_rate_hz,
            0.1,
            1000.0,
        );
        validate_sensors(&mut v, &self.sensors);
        validate_faults(&mut v, &self.faults, self.duration_s);
        v.error.map_or(Ok(()), Err)
    }
}

/// The sensor rates and latency the scheduler relies on, then every other sensor parameter
/// (the sensors crate's [`SensorsConfig::validate`]).
fn validate_sensors(v: &mut Validator<'_>, s: &SensorsConfig) {
    v.range("sensors.lidar.rate_hz", s.lidar.rate_hz, 0.1, 1000.0);
    v.range("sensors.camera.rate_hz", s.camera.rate_hz, 0.1, 1000.0);
    v.range("sensors.camera.latency_s", s.camera.latency_s, 0.0, 10.0);
    v.range("sensors.odometry.rate_hz", s.odometry.rate_hz, 0.1, 1000.0);
    v.range("sensors.imu.rate_hz", s.imu.rate_hz, 0.1, 1000.0);
    if let Err(e) = s.validate() {
        v.fail(&format!("sensors.{}", e.field), e.problem);
    }
}

/// Each `[[faults]]` entry: a window inside the run; `jump_s` only (and always) for
/// `time_jump`.
fn validate_faults(v: &mut Validator<'_>, faults: &[FaultSpec], duration_s: f64) {
    if faults.len() > MAX_FAULTS {
        v.fail(
            "faults",
            format!("at most {MAX_FAULTS} entries, got {}", faults.len()),
        );
        return;
    }
    let end = if duration_s.is_finite() {
        duration_s.clamp(0.0, MAX_DURATION_S)
    } else {
        MAX_DURATION_S
    };
    for (i, f) in faults.iter().enumerate() {
        v.range(&format!("faults[{i}].start_s"), f.start_s, 0.0, end);
        v.range(
            &format!("faults[{i}].duration_s"),
            f.duration_s,
            1e-6,
            MAX_DURATION_S,
        );
        let jump = format!("faults[{i}].jump_s");
        if f.kind == FaultKind::TimeJump {
            if !(f.jump_s.is_finite() && f.jump_s != 0.0 && f.jump_s.abs() <= MAX_TIME_JUMP_S) {
                v.fail(
                    &jump,
                    format!(
                        "a time_jump needs a non-zero jump_s within ±{MAX_TIME_JUMP_S} s, got {}",
                        f.jump_s
                    ),
                );
            }
        } else if f.jump_s != 0.0 {
            v.fail(&jump, "only a time_jump fault takes jump_s".to_string());
        }
    }
}

/// A number for an error message: whole numbers as written (`-1`, `61`), everything else in
/// Rust's shortest round-trip form, so `1e300` stays short.
fn num(x: f64) -> String {
    if x.is_finite() && x == x.trunc() && x.abs() < 1e15 {
        format!("{x}")
    } else {
        format!("{x:?}")
    }
}

/// Collects the first validation failure.
struct Validator<'a> {
    origin: &'a str,
    error: Option<ScenarioError>,
}

impl Validator<'_> {
    fn fail(&mut self, field: &str, problem: String) {
        if self.error.is_none() {
            self.error = Some(ScenarioError::Invalid {
                origin: self.origin.to_string(),
                field: field.to_string(),
                problem,
            });
        }
    }
    /// `0 < x ≤ MAX_PARAMETER`.
    fn positive(&mut self, field: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.fail(field, format!("must be positive, got {}", num(x)));
        } else if x > MAX_PARAMETER {
            self.fail(
                field,
                format!("must be at most {MAX_PARAMETER}, got {}", num(x)),
            );
        }
    }
    /// `0 ≤ x ≤ MAX_PARAMETER`.
    fn non_negative(&mut self, field: &str, x: f64) {
        if !(x.is_finite() && x >= 0.0) {
            self.fail(field, format!("must be zero or positive, got {}", num(x)));
        } else if x > MAX_PARAMETER {
            self.fail(
                field,
                format!("must be at most {MAX_PARAMETER}, got {}", num(x)),
            );
        }
    }
    fn range(&mut self, field: &str, x: f64, lo: f64, hi: f64) {
        if !(x.is_finite() && x >= lo && x <= hi) {
            if x.is_finite() && x <= 0.0 && lo > 0.0 {
                self.fail(field, format!("must be positive, got {}", num(x)));
            } else {
                self.fail(field, format!("must be in [{lo}, {hi}], got {}", num(x)));
            }
        }
    }
}

/// The dotted key (`target.pace_mps`) at byte `offset` of a TOML text: the key on that line,
/// prefixed by the nearest `[table]` header above it.
fn field_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let mut start = offset;
    while start > 0 && !text.is_char_boundary(start) {
        start -= 1;
    }
    let before = &text[..start];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = text[line_start..line_end].trim();
    let line_no = before.matches('\n').count() + 1;
    let table = before[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    let key = if line.starts_with('[') {
        None
    } else {
        line.split_once('=')
            .map(|(k, _)| k.trim().trim_matches('"').to_string())
    };
    match (table, key) {
        (Some(t), Some(k)) if !k.is_empty() => format!("{t}.{k}"),
        (None, Some(k)) if !k.is_empty() => k,
        (Some(t), _) if line.starts_with('[') || line.is_empty() => {
            let here = line.trim_matches(|c| c == '[' || c == ']').trim();
            if here.is_empty() {
                t
            } else {
                here.to_string()
            }
        }
        _ => format!("line {line_no}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_at_names_table_and_key() {
        let text = "name = \"x\"\n[target]\npace_mps = -1\n";
        let off = text.find("-1").unwrap();
        assert_eq!(field_at(text, off), "target.pace_mps");
        assert_eq!(field_at(text, 2), "name");
    }
}
