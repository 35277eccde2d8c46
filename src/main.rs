//! The `liftcell` command line: run learning experiments, measure minimal holding forces,
//! check scenes. Thin by design: everything it does lives in the library crates.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use liftcell_core::backend::BackendInstaller;
use liftcell_core::food::FoodOrigin;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeedType, Scene};
use liftcell_study::results;
use liftcell_study::rollouts;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

/// `println!` that a closed pipe (`liftcell trace … | head -1`) ends quietly with status 0
/// instead of a panic, and any other write error ends the command with its message.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*).map_err(Failure::stdout)?;
    }};
}

/// How a command that does not succeed ends: what it prints and its exit status, decided in
/// one place ([`Failure::exit`]). 2: the input was refused before anything ran; 1: it ran and
/// failed, or found that what it checks does not hold; 3: a plugin probe's library failed to
/// load; 0: standard output was closed (`| head`).
#[derive(Debug)]
enum Failure {
    /// A flag or a file outside what the command accepts (exit 2), printed `error: …`.
    Refused(String),
    /// A scene's problems (exit 2), each at its `file:line:col`.
    Scene(liftcell_core::error::SceneError),
    /// The answer is already on standard output and says it failed (vision found no object, a
    /// replay differs): exit 1, nothing more to print.
    Reported,
    /// The plugin probe's child: the library did not load (exit 3).
    Probe(String),
    /// Standard output was closed by its reader: exit 0, quietly.
    ClosedPipe,
    /// It ran and failed (exit 1).
    Failed(anyhow::Error),
}

type Result<T, E = Failure> = std::result::Result<T, E>;

impl Failure {
    fn stdout(e: std::io::Error) -> Self {
        if e.kind() == std::io::ErrorKind::BrokenPipe { Failure::ClosedPipe } else { Failure::Failed(anyhow::anyhow!("writing to standard output: {e}")) }
    }

    /// Prints the failure and gives the exit status.
    fn exit(self) -> ExitCode {
        match self {
            Failure::Refused(m) => {
                eprintln!("error: {m}");
                ExitCode::from(2)
            }
            Failure::Scene(e) => {
                eprintln!("{e}");
                ExitCode::from(2)
            }
            Failure::Reported => ExitCode::from(1),
            Failure::Probe(m) => {
                eprintln!("{m}");
                ExitCode::from(3)
            }
            Failure::ClosedPipe => ExitCode::SUCCESS,
            Failure::Failed(e) => {
                eprintln!("Error: {e:?}");
                ExitCode::from(1)
            }
        }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Failed(e)
    }
}

impl From<liftcell_core::error::SceneError> for Failure {
    fn from(e: liftcell_core::error::SceneError) -> Self {
        Failure::Scene(e)
    }
}

impl From<liftcell_study::study::Refusal> for Failure {
    fn from(r: liftcell_study::study::Refusal) -> Self {
        Failure::Refused(r.flag())
    }
}

impl From<liftcell_study::StudyError> for Failure {
    fn from(e: liftcell_study::StudyError) -> Self {
        use liftcell_study::StudyError;
        match e {
            StudyError::Scene(e) => Failure::Scene(e),
            StudyError::Refused(r) => Failure::Refused(r.flag()),
            e => Failure::Failed(e.into()),
        }
    }
}

/// Errors of a command that ran and failed (exit 1), whatever their kind.
macro_rules! failed_from {
    ($($e:ty),*) => {$(
        impl From<$e> for Failure {
            fn from(e: $e) -> Self {
                Failure::Failed(e.into())
            }
        }
    )*};
}

failed_from!(
    serde_json::Error,
    ron::Error,
    liftcell::view::ViewError,
    liftcell::export::ExportError,
    liftcell_core::record::RecordingError,
    liftcell::tools::TraceError,
    liftcell_sdh_emulator::EmulatorError,
    liftcell_core::food::PluginError,
    liftcell_ros2::Ros2Error,
    liftcell_core::vision::DepthError
);

#[derive(Parser)]
#[command(name = "liftcell", version, about = "Robot cells that learn to grasp food with minimal force (LIFT)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// An algorithm on the command line, by its one name (`Algorithm::cli_name`): clap lists
/// the five in `--help` and refuses any other with them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct AlgorithmArg(Algorithm);

/// Every algorithm, in `Algorithm::ALL`'s order.
const ALGORITHMS: [AlgorithmArg; 5] = {
    let a = Algorithm::ALL;
    [AlgorithmArg(a[0]), AlgorithmArg(a[1]), AlgorithmArg(a[2]), AlgorithmArg(a[3]), AlgorithmArg(a[4])]
};

impl clap::ValueEnum for AlgorithmArg {
    fn value_variants<'a>() -> &'a [Self] {
        &ALGORITHMS
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.0.cli_name()))
    }
}

impl std::fmt::Display for AlgorithmArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0.cli_name())
    }
}

/// How many roll-outs and episodes, and the seed: the scene's unless given.
#[derive(Args)]
struct StudySize {
    /// Roll-outs (default: the scene's).
    #[arg(long)]
    rollouts: Option<usize>,
    /// Episodes per roll-out (default: the scene's).
    #[arg(long)]
    episodes: Option<usize>,
    /// Seed (default: the scene's).
    #[arg(long)]
    seed: Option<u64>,
}

impl StudySize {
    /// `(rollouts, episodes, seed)` with the scene's defaults; refuses zero roll-outs or episodes.
    fn resolve(&self, s: &liftcell_core::scene::Scene) -> Result<(usize, usize, u64)> {
        let rollouts = count_in("--rollouts", self.rollouts.unwrap_or(s.experiment.rollouts), liftcell_core::limits::ROLLOUTS)?;
        let episodes = count_in("--episodes", self.episodes.unwrap_or(s.experiment.episodes), liftcell_core::limits::EPISODES)?;
        if let Some(m) = liftcell_core::limits::check_study_size(rollouts as u64, episodes as u64) {
            return Err(Failure::Refused(m));
        }
        Ok((rollouts, episodes, self.seed.unwrap_or(s.experiment.seed)))
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene's learning experiment; writes episodes.csv and summary.json.
    Run(RunArgs),
    /// Write one self-contained HTML page that replays recorded episodes (`run --record`): the
    /// hand and food in 3-D, the pads' heatmaps, the forces, the vision stages.
    View(ViewArgs),
    /// Export a recording (`run --record`) as MCAP with ROS 2 messages (Foxglove, ros2 bag).
    Export(ExportArgs),
    /// Re-run the controller and learner on a recording (`run --record`) and check that they
    /// send the same commands; exit status 1 on any difference.
    Replay(ReplayArgs),
    /// Merge the shards of one study (`run --rollout-range A..B`, each into its own folder)
    /// into what the whole study writes.
    Merge(MergeArgs),
    /// Run a scene's study: several algorithms × the scene's roll-outs × episodes, each as
    /// `run` would, then `report.md` and the thesis's figures (SVG and PNG) on shared axes.
    Experiment(ExperimentArgs),
    /// Bisect the smallest constant desired force that holds the scene's object.
    MinForce(MinForceArgs),
    /// Hold objects drawn from the food's size distribution with constant desired forces and
    /// report, per force, how many were held and how many bruised (JSON): the damage model
    /// against the force.
    ForceSweep(ForceSweepArgs),
    /// Print one episode tick by tick (constant desired force) as CSV: for debugging a cell.
    Trace(TraceArgs),
    /// Run the vision pipeline on a reference and an object depth PNG (16-bit, mm).
    Vision(VisionArgs),
    /// Render the scene camera's reference and object depth frames for one object.
    Render(RenderArgs),
    /// Plan the scene's arm trip with one head (`arm:`, docs/arm.md) and write it sampled at
    /// 1 kHz: trip.csv, trip.json (durations, peak speed, acceleration and load on the grasp)
    /// and trip.svg/png.
    Trip(TripArgs),
    /// Measure the vision pipeline's error on simulated objects (scale ~ the food's
    /// distribution) from the scene's camera; prints a JSON table.
    VisionEval(VisionEvalArgs),
    /// Validate a scene (its includes, values, food types and plugins); problems print as
    /// file:line:col: message, all at once, with exit status 2.
    Check(CheckArgs),
    /// Emulate the SDH2 hand controller and the DSACON32m tactile controller on 127.0.0.1,
    /// byte for byte, with the simulation of SCENE (a `Sim` scene) as physics.
    SdhEmulator(SdhEmulatorArgs),
    /// List the food types: compiled in, and run-time plugins found beside the executable,
    /// in LIFTCELL_PLUGIN_PATH, in --dir, or named by a scene.
    Plugins(PluginsArgs),
    /// (Internal) load one plugin library in this process and say whether it loads: the
    /// host runs it as a child before it loads an unknown library itself.
    #[command(hide = true)]
    ProbePlugin(ProbePluginArgs),
}

/// The arguments of `liftcell run`.
#[derive(Args)]
struct RunArgs {
    /// The scene file (RON).
    scene: PathBuf,
    /// The algorithm (default: the scene's).
    #[arg(long)]
    algorithm: Option<AlgorithmArg>,
    #[command(flatten)]
    size: StudySize,
    /// Output folder.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Continue a run that was stopped or killed, from the checkpoints in DIR/checkpoints
    /// (same scene, algorithm, seed and episode count).
    #[arg(long)]
    resume: bool,
    /// Do not write the per-episode checkpoints.
    #[arg(long)]
    no_checkpoints: bool,
    /// Record every tick's sensor frames, commands, forces, link and object poses into this
    /// folder (one roll-out), for `liftcell replay`, `liftcell view` and `liftcell export`.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Record only these episodes of roll-out 0 (comma-separated, e.g. 0,150,299) into
    /// `--record`'s folder, in a run of any number of roll-outs: for `view` and `export`.
    #[arg(long, value_delimiter = ',', requires = "record")]
    record_episodes: Option<Vec<usize>>,
    /// Run only roll-outs A..B (B excluded) of the study, for a Slurm array or GNU parallel;
    /// `liftcell merge` puts the shards together into what the whole study writes.
    #[arg(long, value_name = "A..B")]
    rollout_range: Option<String>,
    /// Replace the run in the output folder (and the recording in `--record`'s folder)
    /// instead of refusing to touch them.
    #[arg(long)]
    force: bool,
}

/// The arguments of `liftcell view`.
#[derive(Args)]
struct ViewArgs {
    /// The recording folder.
    recording: PathBuf,
    /// Which recorded episodes (comma-separated; default: every recorded one, up to 30).
    #[arg(long, value_delimiter = ',')]
    episode: Option<Vec<usize>>,
    /// The page to write.
    #[arg(long, default_value = "replay.html")]
    out: PathBuf,
}

/// The arguments of `liftcell export`.
#[derive(Args)]
struct ExportArgs {
    /// The recording folder.
    recording: PathBuf,
    /// The MCAP file to write.
    #[arg(long)]
    mcap: PathBuf,
}

/// The arguments of `liftcell merge`.
#[derive(Args)]
struct MergeArgs {
    /// The shards' output folders.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Replace the run in the output folder instead of refusing to touch it.
    #[arg(long)]
    force: bool,
}

/// The arguments of `liftcell replay`.
#[derive(Args)]
struct ReplayArgs {
    /// The recording folder.
    recording: PathBuf,
}

/// The arguments of `liftcell experiment`.
#[derive(Args)]
struct ExperimentArgs {
    /// The scene file (RON).
    scene: PathBuf,
    /// Comma-separated algorithms.
    #[arg(long, value_delimiter = ',', default_values_t = ALGORITHMS)]
    algorithms: Vec<AlgorithmArg>,
    #[command(flatten)]
    size: StudySize,
    /// Seeds per algorithm: the study runs at seeds S, S + 1, …, S + N − 1 (S = --seed or the
    /// scene's) into ALGORITHM/seed-S/, and the report pools their roll-outs.
    #[arg(long, default_value_t = 1)]
    seeds: usize,
    /// Output folder.
    #[arg(long, default_value = "results/experiment")]
    out: PathBuf,
    /// Continue a killed study from its checkpoints.
    #[arg(long)]
    resume: bool,
    /// Replace the study in the output folder instead of refusing to touch it.
    #[arg(long)]
    force: bool,
}

/// The arguments of `liftcell min-force`.
#[derive(Args)]
struct MinForceArgs {
    /// The scene file.
    scene: PathBuf,
    /// Which of the feed's food types (default: the first).
    #[arg(long)]
    food: Option<String>,
    /// Object scale (default: the food's mean scale).
    #[arg(long)]
    scale: Option<f64>,
    /// Bisection resolution, N.
    #[arg(long, default_value_t = 0.05)]
    resolution: f64,
    /// Release the load only once the force has settled (the grasp's friction limit)
    /// instead of the scene's protocol.
    #[arg(long)]
    settled: bool,
}

/// The arguments of `liftcell force-sweep`.
#[derive(Args)]
struct ForceSweepArgs {
    /// The scene file.
    scene: PathBuf,
    /// Which of the feed's food types (default: the first).
    #[arg(long)]
    food: Option<String>,
    /// Comma-separated desired forces, N (default: the bottom, middle and top action of
    /// the food's range; the middle one is where the outer loop starts).
    #[arg(long)]
    forces: Option<String>,
    /// Objects per force.
    #[arg(long, default_value_t = 40)]
    objects: usize,
    /// Seed of the size draws.
    #[arg(long, default_value_t = 2019)]
    seed: u64,
}

/// The arguments of `liftcell trace`.
#[derive(Args)]
struct TraceArgs {
    /// The scene file.
    scene: PathBuf,
    /// Which of the feed's food types (default: the first).
    #[arg(long)]
    food: Option<String>,
    /// Desired grasp force, N.
    #[arg(long, default_value_t = 10.0)]
    force: f64,
    /// Object scale (default: the food's mean scale).
    #[arg(long)]
    scale: Option<f64>,
    /// Release the load only after the force settled (the min-force protocol; the default
    /// cell does already). The same spelling as `min-force --settled`.
    #[arg(long)]
    settled: bool,
}

/// The arguments of `liftcell vision`.
#[derive(Args)]
struct VisionArgs {
    /// Depth image without the object.
    #[arg(long)]
    reference: PathBuf,
    /// Depth image with the object.
    #[arg(long)]
    object: PathBuf,
    /// fx,fy,cx,cy in pixels.
    #[arg(long)]
    intrinsics: String,
    /// Write each stage as a PNG here.
    #[arg(long)]
    debug_dir: Option<PathBuf>,
}

/// The arguments of `liftcell render`.
#[derive(Args)]
struct RenderArgs {
    /// The scene file.
    scene: PathBuf,
    /// Which of the feed's food types (default: the first).
    #[arg(long)]
    food: Option<String>,
    /// Output folder (reference.png, object.png, intrinsics.json, truth.json).
    #[arg(long)]
    out: PathBuf,
    /// Object scale (default: the food's mean).
    #[arg(long)]
    scale: Option<f64>,
    /// Seed of the noise and the object's pose on the support.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The arguments of `liftcell trip`.
#[derive(Args)]
struct TripArgs {
    /// The scene file (with an `arm:` section).
    scene: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the place pose, when the scene draws it from a region.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The arguments of `liftcell vision-eval`.
#[derive(Args)]
struct VisionEvalArgs {
    /// The scene file.
    scene: PathBuf,
    /// Which of the feed's food types (default: the first).
    #[arg(long)]
    food: Option<String>,
    /// Objects to render.
    #[arg(long, default_value_t = 200)]
    objects: usize,
    /// Camera model override: d435 | xtion.
    #[arg(long)]
    model: Option<String>,
    /// Camera height above the support override, m.
    #[arg(long)]
    height: Option<f64>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// The arguments of `liftcell check`.
#[derive(Args)]
struct CheckArgs {
    /// The scene file.
    scene: PathBuf,
    /// Also print the composed scene and each food type's resolved spec (RON).
    #[arg(long)]
    print: bool,
}

/// The arguments of `liftcell sdh-emulator`.
#[derive(Args)]
struct SdhEmulatorArgs {
    /// A simulation scene (its hand and physics are the emulated hardware).
    #[arg(long)]
    scene: PathBuf,
    /// The emulated pads' pressure per raw count, Pa [default: the real DSA's 71.4, from
    /// its 250 kPa range over ~3,500 counts]. The contact threshold keeps its pressure.
    #[arg(long)]
    pa_per_count: Option<f64>,
    /// Hand-controller port (the real one listens on 23).
    #[arg(long, default_value_t = 2323)]
    port_hand: u16,
    /// Tactile-controller port (the real one listens on 13000).
    #[arg(long, default_value_t = 13000)]
    port_tactile: u16,
    /// World port (JSON lines: place objects, inject faults, status).
    #[arg(long, default_value_t = 2324)]
    port_world: u16,
    /// Advance the physics one tick per velocity command instead of in real time.
    #[arg(long)]
    lockstep: bool,
    /// Fault: probability of dropping one byte of a hand reply.
    #[arg(long, default_value_t = 0.0)]
    drop_bytes: f64,
    /// Fault: probability of corrupting a tactile frame's CRC.
    #[arg(long, default_value_t = 0.0)]
    corrupt_crc: f64,
    /// Fault: delay every hand reply, ms.
    #[arg(long, default_value_t = 0)]
    delay_ms: u64,
    /// Fault: stop answering after N hand commands (for --stall-ms).
    #[arg(long)]
    stall_after: Option<u64>,
    /// Fault: length of the stall, ms.
    #[arg(long, default_value_t = 1000)]
    stall_ms: u64,
    /// Fault: close the hand connection after N commands.
    #[arg(long)]
    disconnect_after: Option<u64>,
    /// Fault: over-temperature (motion commands answer E29).
    #[arg(long)]
    over_temperature: bool,
    /// Fault: this firmware axis is blocked.
    #[arg(long)]
    blocked_axis: Option<usize>,
    /// Seed of the fault draws.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Publish the scene's simulated camera over the emulator's world on ROS 2, as a camera
    /// driver would (16UC1 depth and CameraInfo; the empty support, or the placed object
    /// lying on it). Needs the `ros2` build.
    #[arg(long)]
    ros2_camera: bool,
    /// The camera node's depth topic.
    #[arg(long, default_value = "/camera/depth/image_rect_raw")]
    camera_depth_topic: String,
    /// The camera node's CameraInfo topic.
    #[arg(long, default_value = "/camera/depth/camera_info")]
    camera_info_topic: String,
    /// The camera node's DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    camera_domain: Option<u16>,
    /// The camera node's frame rate, Hz.
    #[arg(long, default_value_t = 30.0)]
    camera_rate: f64,
    /// Publish reliable instead of best effort.
    #[arg(long)]
    camera_reliable: bool,
}

/// The arguments of `liftcell plugins`.
#[derive(Args)]
struct PluginsArgs {
    /// Also load the plugins this scene lists.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// More folders to look for plugin libraries in.
    #[arg(long)]
    dir: Vec<PathBuf>,
}

/// The arguments of `liftcell probe-plugin`.
#[derive(Args)]
struct ProbePluginArgs {
    /// The library.
    path: PathBuf,
}

/// Loads a scene and resolves its feed (loading its plugins); every problem of it refused.
fn load_scene(path: &Path) -> Result<(Arc<Scene>, Vec<FeedType>)> {
    let (s, feed) = liftcell::load_scene(path)?;
    Ok((Arc::new(s), feed))
}

/// The feed type named `--food` (default: the first).
fn pick_food(scene: &Scene, feed: &[FeedType], name: Option<&str>) -> Result<FeedType> {
    match name {
        None => feed.first().cloned().ok_or_else(|| Failure::Refused(format!("{}: the feed is empty", scene.source.display()))),
        Some(n) => feed.iter().find(|t| t.spec.name == n).cloned().ok_or_else(|| {
            Failure::Refused(format!("--food: the scene feeds {}, not `{n}`", feed.iter().map(|t| t.spec.name.as_str()).collect::<Vec<_>>().join(", ")))
        }),
    }
}

/// The installer of the backend the scene selects.
fn backend_for(scene: &Scene) -> Result<Box<BackendInstaller>> {
    liftcell::backends().installer(scene).map_err(|e| Failure::Scene(e.located(scene)))
}

fn main() -> ExitCode {
    match command(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => f.exit(),
    }
}

fn command(command: Command) -> Result<()> {
    match command {
        Command::Check(args) => check(args),
        Command::SdhEmulator(args) => sdh_emulator(args),
        Command::ProbePlugin(args) => probe_plugin(args),
        Command::Plugins(args) => plugins(args),
        Command::Vision(args) => vision(args),
        Command::Render(args) => render(args),
        Command::Trip(args) => trip(args),
        Command::VisionEval(args) => vision_eval(args),
        Command::Trace(args) => trace(args),
        Command::ForceSweep(args) => force_sweep(args),
        Command::MinForce(args) => min_force(args),
        Command::Experiment(args) => experiment(args),
        Command::Replay(args) => replay(args),
        Command::View(args) => view(args),
        Command::Export(args) => export(args),
        Command::Merge(args) => merge(args),
        Command::Run(args) => run(args),
    }
}

fn check(args: CheckArgs) -> Result<()> {
    let CheckArgs { scene, print } = args;
    let (s, feed) = load_scene(&scene)?;
    // Building the backend reads its own files (the simulation's URDF model).
    backend_for(&s)?;
    if print {
        out!("// composed from: {}", s.composed.files().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "));
        out!("{}", s.composed.text);
        for t in &feed {
            let spec = ron::ser::to_string_pretty(&t.spec, ron::ser::PrettyConfig::default())?;
            out!("// food type `{}` {} as resolved:\n{spec}", t.spec.name, t.food.version());
        }
    }
    let types: Vec<String> = feed.iter().map(|t| format!("{} {}", t.spec.name, t.food.version())).collect();
    out!("{}: ok ({})", scene.display(), types.join(", "));
    Ok(())
}

fn sdh_emulator(args: SdhEmulatorArgs) -> Result<()> {
    let SdhEmulatorArgs {
        scene,
        pa_per_count,
        port_hand,
        port_tactile,
        port_world,
        lockstep,
        drop_bytes,
        corrupt_crc,
        delay_ms,
        stall_after,
        stall_ms,
        disconnect_after,
        over_temperature,
        blocked_axis,
        seed,
        ros2_camera,
        camera_depth_topic,
        camera_info_topic,
        camera_domain,
        camera_rate,
        camera_reliable,
    } = args;
    use liftcell_sdh_emulator::{Emulator, EmulatorConfig, Faults};
    let (s, _) = load_scene(&scene)?;
    let faults = Faults {
        drop_byte_probability: drop_bytes,
        corrupt_crc_probability: corrupt_crc,
        delay_ms,
        stall_after,
        stall_ms,
        disconnect_after,
        over_temperature,
        blocked_axis,
    };
    if let Some((field, m)) = faults.check().into_iter().next() {
        let flag = match field.as_str() {
            "faults.drop_byte_probability" => "--drop-bytes",
            "faults.corrupt_crc_probability" => "--corrupt-crc",
            "faults.blocked_axis" => "--blocked-axis",
            "faults.delay_ms" => "--delay-ms",
            _ => "--stall-ms",
        };
        return Err(Failure::Refused(format!("{flag}: {m}")));
    }
    let mut pads = liftcell_core::hand::PadCalibration::DSA;
    if let Some(pa) = pa_per_count {
        if let Some(m) = liftcell_core::limits::PAD_PA_PER_COUNT.check(pa) {
            return Err(Failure::Refused(format!("--pa-per-count: {m}")));
        }
        pads = pads.with_pa_per_count(pa);
    }
    for (flag, topic) in [("--camera-depth-topic", &camera_depth_topic), ("--camera-info-topic", &camera_info_topic)] {
        if let Err(m) = liftcell_core::scene::check_ros_topic(topic) {
            return Err(Failure::Refused(format!("{flag}: {m}")));
        }
    }
    flag_in("--camera-rate", camera_rate, liftcell_core::limits::CAMERA_RATE_HZ)?;
    let camera_scene = s.clone();
    let emu =
        Emulator::start(EmulatorConfig { scene: s, pads, hand_port: port_hand, tactile_port: port_tactile, world_port: port_world, lockstep, faults, seed })?;
    #[cfg(feature = "ros2")]
    let _camera = if ros2_camera {
        let domain = liftcell_core::scene::ros_domain(camera_domain).map_err(|e| Failure::Refused(format!("--camera-domain: {e}")))?;
        let config = liftcell_ros2::node::CameraNodeConfig {
            domain,
            depth: camera_depth_topic.clone(),
            info: camera_info_topic.clone(),
            rate_hz: camera_rate,
            reliable: camera_reliable,
        };
        let node = liftcell::ros2::emulator_camera(&camera_scene, emu.support_watch(), config)?;
        out!(
            "sdh-emulator: camera on ROS 2 domain {domain}: {camera_depth_topic}, {camera_info_topic} at {camera_rate} Hz ({})",
            if camera_reliable { "reliable" } else { "best effort" }
        );
        Some(node)
    } else {
        None
    };
    #[cfg(not(feature = "ros2"))]
    if ros2_camera {
        let _ = (&camera_scene, camera_domain, camera_reliable);
        return Err(Failure::Refused("--ros2-camera: this liftcell was built without ROS 2: build with `cargo build --release --features ros2`".into()));
    }
    out!(
        "sdh-emulator: hand 127.0.0.1:{}, tactile 127.0.0.1:{}, world 127.0.0.1:{} ({})",
        emu.hand_port,
        emu.tactile_port,
        emu.world_port,
        if lockstep { "lockstep" } else { "real time" }
    );
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    emu.wait();
    Ok(())
}

fn probe_plugin(args: ProbePluginArgs) -> Result<()> {
    let ProbePluginArgs { path } = args;
    // The child side of `probe_plugin`: load without probing again.
    liftcell::foods().load_plugin(&path).map(|_| ()).map_err(|e| Failure::Probe(e.to_string()))
}

fn plugins(args: PluginsArgs) -> Result<()> {
    let PluginsArgs { scene, dir } = args;
    let mut reg = liftcell::foods_probed();
    let mut dirs = liftcell_core::scene::plugin_dirs();
    dirs.extend(dir);
    let refused = liftcell::tools::scan_plugins(&mut reg, &dirs);
    if let Some(scene) = scene {
        liftcell::backends().load_scene(&scene, &mut reg)?;
    }
    out!("{:<14} {:<9} from", "food type", "version");
    for (food, origin) in reg.entries() {
        let from = match origin {
            FoodOrigin::CompiledIn => "compiled in".to_owned(),
            FoodOrigin::Plugin(p) => p.display().to_string(),
        };
        out!("{:<14} {:<9} {from}", food.name(), food.version());
    }
    for r in refused {
        out!("refused: {r}");
    }
    Ok(())
}

fn vision(args: VisionArgs) -> Result<()> {
    let VisionArgs { reference, object, intrinsics, debug_dir } = args;
    use liftcell_core::vision::{DepthImage, Intrinsics, VisionParams, detect, write_debug_images};
    let k = Intrinsics::parse(&intrinsics).map_err(|e| Failure::Refused(format!("--intrinsics: {e}")))?;
    let r = DepthImage::read_png(&reference).map_err(|e| Failure::Refused(format!("--reference: {e}")))?;
    let o = DepthImage::read_png(&object).map_err(|e| Failure::Refused(format!("--object: {e}")))?;
    if let Some((field, m)) = k.check(r.width, r.height).into_iter().next() {
        return Err(Failure::Refused(format!("--intrinsics: {field} {m}")));
    }
    let p = VisionParams::default();
    let result = match debug_dir {
        Some(dir) => write_debug_images(&r, &o, &k, &p, &dir)?,
        None => detect(&r, &o, &k, &p),
    };
    match result {
        Ok(objects) => {
            out!("{}", serde_json::to_string_pretty(&serde_json::json!({ "objects": objects }))?);
            Ok(())
        }
        Err(e) => {
            out!("{}", serde_json::to_string_pretty(&serde_json::json!({ "objects": [], "error": e.to_string() }))?);
            Err(Failure::Reported)
        }
    }
}

fn render(args: RenderArgs) -> Result<()> {
    let RenderArgs { scene, food, out, scale, seed } = args;
    let (s, feed) = load_scene(&scene)?;
    let food = pick_food(&s, &feed, food.as_deref())?;
    let scale = flag_in("--scale", scale.unwrap_or(food.spec.scale.mean), liftcell_core::limits::SCALE)?;
    let k = liftcell::tools::render(&s, &food, scale, seed, &out)?;
    out!("wrote {0}/reference.png, {0}/object.png, {0}/intrinsics.json (--intrinsics {1},{2},{3},{4})", out.display(), k.fx, k.fy, k.cx, k.cy);
    Ok(())
}

fn trip(args: TripArgs) -> Result<()> {
    let TripArgs { scene, out, seed } = args;
    let (s, _) = load_scene(&scene)?;
    let Some(arm) = &s.arm else {
        return Err(Failure::Refused(format!("{}: has no `arm:` section (docs/arm.md)", scene.display())));
    };
    if out.exists() && !out.is_dir() {
        return Err(Failure::Refused(format!("--out {}: is not a folder", out.display())));
    }
    for name in ["trip.csv", "trip.json", "trip.svg", "trip.png"] {
        liftcell_study::results::check_output("--out", &out.join(name), &[&scene, &arm.urdf]).map_err(Failure::Refused)?;
    }
    let summary = match liftcell_study::trip::write_trip(&s, seed, &out) {
        Err(e @ (liftcell_study::StudyError::Trip(_) | liftcell_study::StudyError::Arm(_))) => {
            return Err(Failure::Scene(liftcell_core::SceneError { issues: vec![s.issue_at("arm", e.to_string())] }));
        }
        other => other?,
    };
    out!("{}", serde_json::to_string_pretty(&summary)?);
    out!("wrote {0}/trip.csv, {0}/trip.json and {0}/trip.svg|png", out.display());
    Ok(())
}

fn vision_eval(args: VisionEvalArgs) -> Result<()> {
    let VisionEvalArgs { scene, food, objects, model, height, seed } = args;
    let (s, feed) = load_scene(&scene)?;
    let food = pick_food(&s, &feed, food.as_deref())?;
    let mut s = (*s).clone();
    match model.as_deref() {
        Some("d435") => s.camera.model = liftcell_core::scene::CameraModel::RealSenseD435,
        Some("xtion") => s.camera.model = liftcell_core::scene::CameraModel::AsusXtion,
        Some(other) => return Err(Failure::Refused(format!("--model: expected d435 or xtion, got `{other}`"))),
        None => {}
    }
    if let Some(h) = height {
        s.camera.position_m = vec![0.0, 0.0, flag_in("--height", h, liftcell_core::limits::CAMERA_HEIGHT_M)?];
    }
    let objects = count_in("--objects", objects, liftcell_core::limits::OBJECTS)?;
    let report = liftcell::tools::vision_eval(&s, &food, objects, seed);
    out!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn trace(args: TraceArgs) -> Result<()> {
    let TraceArgs { scene, food, force, scale, settled } = args;
    let (s, feed) = load_scene(&scene)?;
    let food = pick_food(&s, &feed, food.as_deref())?;
    flag_in("--force", force, liftcell_core::limits::Range::new(0.0, food.spec.max_grasp_force_n, "N"))?;
    let scale = flag_in("--scale", scale.unwrap_or(food.spec.scale.mean), liftcell_core::limits::SCALE)?;
    out!("{}", liftcell::tools::TRACE_HEADER);
    let row = |row: String| {
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), "{row}")
    };
    liftcell::tools::trace(&s, food, force, scale, settled, row).map_err(|e| match e {
        liftcell::tools::TraceError::Write(e) => Failure::stdout(e),
        liftcell::tools::TraceError::Backend(e) => Failure::Scene(e.located(&s)),
        e => Failure::Failed(e.into()),
    })?;
    Ok(())
}

fn force_sweep(args: ForceSweepArgs) -> Result<()> {
    let ForceSweepArgs { scene, food, forces, objects, seed } = args;
    let (s, feed) = load_scene(&scene)?;
    let food = pick_food(&s, &feed, food.as_deref())?;
    let forces: Vec<f64> = match forces {
        Some(list) => list
            .split(',')
            .map(|f| {
                f.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .ok_or_else(|| Failure::Refused(format!("--forces: `{f}` is not a force in N")))
            })
            .collect::<Result<_>>()?,
        None => rollouts::sweep_forces(&food.spec.learning.actions),
    };
    let objects = count_in("--objects", objects, liftcell_core::limits::OBJECTS)?;
    let scales = rollouts::sweep_scales(&food, objects, seed);
    let backend = backend_for(&s)?;
    let bar = ProgressBar::new((forces.len() * objects) as u64);
    let records = rollouts::force_sweep(&s, &food, &forces, &scales, backend.as_ref(), &|| bar.inc(1))?;
    bar.finish_and_clear();
    let table = liftcell::tools::force_sweep_table(&food.spec.name, &forces, &scales, &records);
    out!("{}", serde_json::to_string_pretty(&table)?);
    Ok(())
}

fn min_force(args: MinForceArgs) -> Result<()> {
    let MinForceArgs { scene, food, scale, resolution, settled } = args;
    let (s, feed) = load_scene(&scene)?;
    let food = pick_food(&s, &feed, food.as_deref())?;
    let scale = flag_in("--scale", scale.unwrap_or(food.spec.scale.mean), liftcell_core::limits::SCALE)?;
    let resolution = flag_in("--resolution", resolution, liftcell_core::limits::RESOLUTION_N)?;
    let backend = backend_for(&s)?;
    let m = rollouts::measure_min_force(&s, &food, scale, resolution, settled, backend.as_ref())?;
    let g = backend.gravity_m_s2;
    let out = serde_json::json!({
        "food": food.spec.name,
        "min_force_n": m.min_force_n,
        "mass_kg": m.mass_kg,
        "friction": m.friction,
        "scale": m.scale,
        "m_g_over_2_mu_n": m.parallel_estimate_n(g),
        "pad_tilt_deg": m.pad_tilt_rad.to_degrees(),
        "static_estimate_n": m.static_estimate_n(g),
        "trials": m.trials,
    });
    out!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn experiment(args: ExperimentArgs) -> Result<()> {
    let ExperimentArgs { scene, algorithms, size, seeds, out, resume, force } = args;
    let (s, feed) = load_scene(&scene)?;
    let algorithms: Vec<Algorithm> = algorithms.into_iter().map(|a| a.0).collect();
    let (rollouts, episodes, seed) = size.resolve(&s)?;
    let seeds = liftcell_study::study::experiment_seeds(seed, seeds, algorithms.len(), rollouts, episodes)?;
    guard_output(&out, resume, force, "another study")?;
    let mut labels = Vec::new();
    for a in &algorithms {
        for &sd in &seeds {
            guard_output(&liftcell_study::study::study_dir(&out, *a, sd, seeds.len()), resume, force, "another study's run")?;
            labels.push(if seeds.len() > 1 { format!("{} seed {sd}", a.cli_name()) } else { a.cli_name().to_owned() });
        }
    }
    let (_multi, bars) = episode_bars(labels, (rollouts * episodes) as u64);
    let plan = liftcell_study::study::Experiment { algorithms, rollouts, episodes, seeds, resume };
    let done = liftcell_study::study::run_experiment(&s, &feed, &plan, &out, &|i| bars[i].inc(1))?;
    bars.iter().for_each(ProgressBar::finish);
    out!("{}", done.report);
    eprintln!("wrote {0}/report.md, {0}/fig_*.svg|png and one folder per algorithm", out.display());
    Ok(())
}

fn view(args: ViewArgs) -> Result<()> {
    let ViewArgs { recording, episode, out } = args;
    results::check_output("--out", &out, &[&recording]).map_err(Failure::Refused)?;
    let rec = liftcell::view::Recorded::read(&recording)?;
    let (s, feed) = load_scene(&rec.meta.scene)?;
    rec.check_links(&recording, &s)?;
    let episodes = match episode {
        Some(list) => {
            // Each episode once, in the order asked; a page holds at most 30.
            let mut seen = std::collections::BTreeSet::new();
            let list: Vec<usize> = list.into_iter().filter(|e| seen.insert(*e)).collect();
            if list.len() > liftcell::view::MAX_PAGE_EPISODES {
                return Err(Failure::Refused(format!("--episode: {} episodes, a page holds at most {}", list.len(), liftcell::view::MAX_PAGE_EPISODES)));
            }
            list
        }
        None if rec.objects.len() <= 30 => rec.episode_indices(),
        None => {
            return Err(Failure::Refused(format!(
                "{} holds {} episodes: choose up to 30 with --episode (for example --episode {})",
                recording.display(),
                rec.objects.len(),
                rec.episode_indices()[0]
            )));
        }
    };
    let data = liftcell::view::page_data(&recording, &rec, &s, &feed, &episodes)?;
    let page = liftcell::view::render_page(&data)?;
    results::write_text_atomic(&out, &page)?;
    eprintln!("wrote {} ({:.1} MB, {} episode(s))", out.display(), page.len() as f64 / 1e6, episodes.len());
    Ok(())
}

fn merge(args: MergeArgs) -> Result<()> {
    let MergeArgs { shards, out, force } = args;
    guard_output(&out, false, force, "another run")?;
    let summary = liftcell_study::study::merge_shards(&shards, &out, liftcell::load_scene)?;
    out!("{}", serde_json::to_string_pretty(&summary)?);
    eprintln!("merged {} shards ({} roll-outs) into {}", shards.len(), summary.rollouts, out.display());
    Ok(())
}

fn export(args: ExportArgs) -> Result<()> {
    let ExportArgs { recording, mcap } = args;
    results::check_output("--mcap", &mcap, &[&recording]).map_err(Failure::Refused)?;
    let rec = liftcell::view::Recorded::read(&recording)?;
    let (s, _) = load_scene(&rec.meta.scene)?;
    rec.check_links(&recording, &s)?;
    // Written beside the target under a name no other run uses, renamed into place whole;
    // removed if anything fails.
    let mut n = 0;
    results::write_atomic(&mcap, |f| {
        n = liftcell::export::export_mcap(&recording, &rec, &s, f).map_err(std::io::Error::other)?;
        Ok(())
    })
    .with_context(|| format!("writing {}", mcap.display()))?;
    eprintln!("wrote {} ({n} messages, {} ticks)", mcap.display(), rec.ticks.len());
    Ok(())
}

fn replay(args: ReplayArgs) -> Result<()> {
    let ReplayArgs { recording } = args;
    let report = liftcell_study::study::replay_recording(&recording, liftcell::load_scene)?;
    out!("{}", serde_json::to_string_pretty(&report)?);
    if let Some(why) = &report.error {
        eprintln!("{}: {why}", recording.display());
    }
    if let Some(first) = report.missing_frames.first() {
        eprintln!("{}: recording incomplete: {} depth frame file(s) missing, first {first}", recording.display(), report.missing_frames.len());
    }
    if !report.identical {
        return Err(Failure::Reported);
    }
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    let RunArgs { scene, algorithm, size, out, resume, no_checkpoints, record, record_episodes, rollout_range, force } = args;
    let (s, feed) = load_scene(&scene)?;
    let algorithm = algorithm.map_or(s.learner.algorithm, |a| a.0);
    let (rollouts, episodes, seed) = size.resolve(&s)?;
    let rollout_range = rollout_range.map(|r| parse_range(&r)).transpose()?;
    let study =
        liftcell_study::study::Study { algorithm, rollouts, episodes, seed, checkpoints: !no_checkpoints, resume, record, record_episodes, rollout_range };
    study.check()?;
    guard_output(&out, resume, force, "another run")?;
    study.check_resume(&out)?;
    if let Some(dir) = study.recording_in_the_way(force) {
        return Err(Failure::Refused(format!("{} holds a recording: pass --force to replace it, or record into another folder", dir.display())));
    }
    let shown = study.rollout_range.clone().unwrap_or(0..rollouts);
    let first = shown.start;
    let (_multi, bars) = episode_bars(shown.map(|r| format!("roll-out {r}")).collect(), episodes as u64);
    let (result, summary) = liftcell_study::study::run_study(&s, &feed, &study, &out, &|r| bars[r - first].inc(1))?;
    bars.iter().for_each(ProgressBar::finish);
    out!("{}", serde_json::to_string_pretty(&summary)?);
    for (r, why) in &result.stopped {
        eprintln!("roll-out {r} stopped early: {why}");
    }
    eprintln!(
        "success over the last {} episodes: {:.1} ± {:.1} %{}",
        summary.figures.success_window,
        100.0 * summary.figures.success_last_window.mean,
        100.0 * summary.figures.success_last_window.std,
        s.experiment.reference.as_ref().map(|r| format!(" — reference: {r}")).unwrap_or_default()
    );
    eprintln!(
        "wrote {0}/episodes.csv, {0}/summary.json, {0}/skipped.csv, {0}/learners/ and {0}/success.svg|png{1}",
        out.display(),
        if feed.len() > 1 { format!(" and {}/success_by_type.svg|png", out.display()) } else { String::new() }
    );
    Ok(())
}

/// `A..B` (roll-outs A to B−1), refused (exit 2) unless it reads as one; whether it lies in
/// the study is the study's check.
fn parse_range(text: &str) -> Result<std::ops::Range<usize>> {
    let parsed = text.split_once("..").and_then(|(a, b)| Some((a.trim().parse::<usize>().ok()?, b.trim().parse::<usize>().ok()?)));
    match parsed {
        Some((a, b)) => Ok(a..b),
        None => Err(Failure::Refused(format!("--rollout-range: expected A..B (roll-outs A to B−1, e.g. 0..5), got `{text}`"))),
    }
}

/// One progress bar per label, each counting `len` episodes, stacked.
fn episode_bars(labels: Vec<String>, len: u64) -> (MultiProgress, Vec<ProgressBar>) {
    let width = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let template = format!("{{prefix:>{width}}} [{{bar:40}}] {{pos}}/{{len}} episodes {{elapsed_precise}} eta {{eta}}");
    let style = ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("=> ");
    let multi = MultiProgress::new();
    let bars = labels
        .into_iter()
        .map(|label| {
            let b = multi.add(ProgressBar::new(len));
            b.set_style(style.clone());
            b.set_prefix(label);
            b
        })
        .collect();
    (multi, bars)
}

/// The results folder's rule (`liftcell_study::study::prepare_out`), refused (exit 2) with the
/// command line's words for its remedies.
fn guard_output(out: &Path, resume: bool, force: bool, what: &str) -> Result<()> {
    match liftcell_study::study::prepare_out(out, resume, force, what) {
        Ok(()) => Ok(()),
        Err(liftcell_study::study::OutRefusal::Occupied(m)) => {
            Err(Failure::Refused(format!("{m}: pass --resume to continue it, --force to replace it, or another --out")))
        }
        Err(liftcell_study::study::OutRefusal::Refused(r)) => Err(r.into()),
    }
}

/// A flag's value against its bound in `liftcell_core::limits`: refused (exit 2) with the
/// flag's name and the range.
fn flag_in(flag: &str, v: f64, range: liftcell_core::limits::Range) -> Result<f64> {
    match range.check(v) {
        Some(m) => Err(Failure::Refused(format!("{flag}: {m}"))),
        None => Ok(v),
    }
}

/// A count flag against its bound.
fn count_in(flag: &str, v: usize, range: liftcell_core::limits::Range) -> Result<usize> {
    match range.check_count(v as u64) {
        Some(m) => Err(Failure::Refused(format!("{flag}: {m}"))),
        None => Ok(v),
    }
}
