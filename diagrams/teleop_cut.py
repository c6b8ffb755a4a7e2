"""The whole teleoperated cut as one Diagram: ground side, link, robot, world, monitor.

    ground                      link (delay)             orbit
    ScriptedOperator ─┬─> uplink ─────────────> MotionGate ─> HybridForceController ─> plant
      ^               └─> GroundTaskModel (ghost)   ^ abort        ^ force_measured     │
      │                                             │              │                    v
      │                                             │          ft_sensor <───── MliContactPlant
      │                                             │              │ (noise, bias, 500 Hz)
      └──────── downlink <── telemetry <── TaskMonitorSystem <── ForceSensor (100 Hz hold)

Only the robot side acts at once on a failure; the operator sees it a downlink delay later
and adds a reaction time. Every signal crossing the link goes through a TeleopChannel.

The force loop closes on the F/T sensor, as on the robot: the fast sensor model
(mlicut.diagrams.ft_sensor) adds the scenario's `[sensor]` noise and bias at the controller's
rate, and the monitor's 100 Hz samples are taken from that same signal (ForceSensor with no
noise or bias of its own), so controller and monitor see the same noise and bias. Its noise
is seeded per Context: call `TeleopCut.initialize` on every Context before simulating.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from mlicut.diagrams.ft_sensor import FtSensorParams, make_ft_sensor, seed_ft_sensor
from mlicut.diagrams.scenario import Scenario
from mlicut.diagrams.scene import SceneHandles, add_arm_and_cutter, add_scene, load_scene_spec
from mlicut.monitor import MonitorParams
from mlicut.monitor.errors import InputError
from mlicut.systems.force_sensor import ForceSensor, SensorFaultSchedule
from mlicut.systems.ground_task_model import GroundTaskModel
from mlicut.systems.hybrid_force_controller import HybridForceController
from mlicut.systems.meshcat_overlay import MeshcatOverlay
from mlicut.systems.mli_contact_plant import MliContactPlant
from mlicut.systems.motion_gate import COMMAND_TIMEOUT, SPEED_MARGIN, MotionGate
from mlicut.systems.scripted_operator import CutPlan, ScriptedOperator
from mlicut.systems.seam import Seam
from mlicut.systems.signal_pack import SignalPack
from mlicut.systems.signals import (
    CMD_RESUME,
    CMD_SIZE,
    LOG_GROUPS,
    TLM_ABORT,
    TLM_CONDITION,
    TLM_F_N,
    TLM_F_T,
    TLM_P,
    TLM_SIZE,
    TLM_TRUTH,
)
from mlicut.systems.task_monitor_system import (
    OUT_ABORT,
    OUT_CONDITION,
    OUT_F_N,
    OUT_F_T,
    OUT_SIZE,
    TaskMonitorSystem,
)
from mlicut.systems.teleop_channel import TeleopChannel
from pydrake.geometry import (
    IllustrationProperties,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
    RoleAssign,
)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    Adder,
    AffineSystem,
    ConstantVectorSource,
    DiscreteDerivative,
    LogVectorOutput,
    MatrixGain,
    VectorLogSink,
)
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

PLANT_STEP = 1e-3  # s; the penalty contact runs at this step
# s; the WAM's joint-torque loop runs at 500 Hz (as Barrett's own controllers do); the
# controller's force-hold and tracking tests pass at this period, and it halves the
# Python cost per plant step.
CONTROL_PERIOD = 2e-3
MONITOR_PERIOD = 0.01  # s; the paper's 100 Hz force sampling
LOG_PERIOD = 0.01  # s
GHOST_PERIOD = 0.04  # s
APPROACH_HEIGHT = 0.02  # m above the seam start where the arm begins
# Sampling order inside each 10 ms: the sensor samples at k·T, the monitor processes that
# sample one plant step later, and the gate acts one step after the monitor.
MONITOR_OFFSET = PLANT_STEP
GATE_OFFSET = 2 * PLANT_STEP


@dataclass
class TeleopCut:
    """The built Diagram and the handles callers need."""

    diagram: Diagram
    plant: MultibodyPlant
    scene: SceneHandles
    seam: Seam
    scenario: Scenario
    monitor_params: MonitorParams
    log_sink: VectorLogSink
    q0: np.ndarray
    horizon: float  # s after an onset over which travel and peak force are measured
    meshcat: Any = None
    systems: dict[str, Any] = field(default_factory=dict)

    def initialize(self, root_context: Context) -> None:
        """Put the arm at its start configuration in `root_context` and seed the F/T
        sensor's noise from the scenario's seed: call it on every Context of `diagram`
        before simulating (without it the noise depends on how many RandomSources the
        process built before, and runs are not reproducible)."""
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositions(plant_context, self.scene.wam, self.q0)
        self.plant.SetVelocities(plant_context, self.scene.wam, np.zeros(7))
        ft = self.systems["ft_sensor"]
        seed_ft_sensor(ft, ft.GetMyMutableContextFromRoot(root_context),
                       ft_sensor_seed(self.scenario.seed))


def ft_sensor_seed(scenario_seed: int) -> int:
    """The F/T sensor's noise seed, apart from the other seeded systems' (the channels use
    2·seed + 1 and + 2, the 100 Hz ForceSensor + 3)."""
    return scenario_seed * 2 + 4


def cut_plan(scenario: Scenario, seam: Seam, p_W_start) -> CutPlan:
    """The operator's plan from the scenario's [cut] and [operator] sections."""
    cut, op = scenario.cut, scenario.operator
    sign = -1.0 if cut.strategy == "tension" else 1.0
    return CutPlan(
        seam=seam,
        force_control=cut.force_control,
        force_set_point=sign * cut.force_setpoint,
        cutting_speed=cut.speed,
        s_start=cut.start,
        stop_at=(cut.start + cut.length) if cut.length > 0 else None,
        pauses=cut.pauses,
        p_W_start=tuple(float(x) for x in p_W_start),
        approach_height=APPROACH_HEIGHT,
        depth=sign * cut.depth,
        depth_variation=cut.depth_variation,
        reaction_time=op.reaction_time,
        backoff=op.backoff,
        wait=op.resume_wait,
        seed=scenario.seed,
    )


def check_scenario(scenario: Scenario) -> None:
    """Everything the builder would refuse in `scenario`, as one-line InputErrors, before
    any Drake system is built (the loader has checked the rest)."""
    seams = load_scene_spec().seams
    if scenario.cut.seam not in seams:
        raise InputError(f"unknown seam {scenario.cut.seam!r} (scene has "
                         f"{', '.join(seams)})", path=scenario.source, field="cut.seam")


def _selector(rows: int, cols: int, pairs: list[tuple[int, int]]) -> np.ndarray:
    """A 0/1 matrix with M[r, c] = 1 for each (r, c): picks entries of a vector."""
    m = np.zeros((rows, cols))
    for r, c in pairs:
        m[r, c] = 1.0
    return m


def _make_ghost(builder: DiagramBuilder, scene_graph) -> MultibodyPositionToGeometryPose:
    """A kinematic copy of the arm and tool, drawn translucent, never simulated."""
    ghost = MultibodyPlant(0.0)
    ghost.RegisterAsSourceForSceneGraph(scene_graph)
    add_arm_and_cutter(ghost, prefix="ghost")
    ghost.Finalize()
    source = ghost.get_source_id()
    inspector = scene_graph.model_inspector()
    ghost_ids = []
    for i in range(ghost.num_bodies()):
        frame_id = ghost.GetBodyFrameIdIfExists(ghost.get_body(BodyIndex(i)).index())
        if frame_id is not None:
            ghost_ids.extend(inspector.GetGeometries(frame_id))
    for gid in ghost_ids:
        if inspector.GetProximityProperties(gid) is not None:
            scene_graph.RemoveRole(source, gid, Role.kProximity)
        if inspector.GetPerceptionProperties(gid) is not None:
            scene_graph.RemoveRole(source, gid, Role.kPerception)
        if inspector.GetIllustrationProperties(gid) is not None:
            # Remove and assign anew: replacing illustration properties in place makes
            # SceneGraph warn about visualizers even when none exists yet.
            props = IllustrationProperties()
            props.AddProperty("phong", "diffuse", Rgba(0.3, 0.6, 1.0, 0.25))
            scene_graph.RemoveRole(source, gid, Role.kIllustration)
            scene_graph.AssignRole(source, gid, props, RoleAssign.kNew)
    to_pose = builder.AddNamedSystem("ghost_geometry", MultibodyPositionToGeometryPose(ghost))
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(source))
    return to_pose


def make_teleop_cut(*, scenario: Scenario, monitor_enabled: bool = True, meshcat=None,
                    live: bool = False) -> TeleopCut:
    """Build the Diagram of one teleoperated cut: the ground, the link and the orbit (the
    module docstring's picture), each added by its own step, joined by named ports.

    Args:
        scenario: the cut (see mlicut.diagrams.scenario).
        monitor_enabled: False flies without the on-board Task Monitor's abort: it still runs
            and is logged, but the gate never latches and the telemetry shows no abort.
        meshcat: draw the scene, the overlay and the ghost into this Meshcat.
        live: add the tuning sliders and the resume button to `meshcat`.
    """
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=PLANT_STEP)
    plant.set_name("plant")
    scene = add_scene(plant)
    plant.Finalize()
    # The MLI contact plant is the only contact model (the models carry no collision
    # geometry): Drake's own contact would fight the compliant MLI surface.
    assert plant.num_collision_geometries() == 0

    check_scenario(scenario)
    seam = scene.seam(scenario.cut.seam)
    q0 = scene.solve_seam_point(seam, scenario.cut.start, height=APPROACH_HEIGHT,
                                q_seed=scene.q0)
    params = MonitorParams(sensor_period=1.0 / scenario.sensor.rate).replace(**scenario.monitor)

    # The ghost is drawn for the operator's eyes: headless, nothing reads it.
    ground = _add_ground(builder, scenario, seam, q0, params,
                         meshcat if live else None, ghost=meshcat is not None)
    link = _add_link(builder, scenario, ground.operator.initial_command())
    plan = ground.operator.plan  # the gate's speed limit: the plan's fastest seam motion
    orbit = _add_orbit(builder, plant, scene, seam, scenario, params, q0,
                       ground.operator.initial_command(), monitor_enabled,
                       (1.0 + SPEED_MARGIN) * max(plan.cutting_speed, plan.backoff_speed,
                                                  plan.return_speed))

    # Up: ground -> uplink -> gate and the monitor's reset; down: telemetry -> operator.
    builder.Connect(ground.command, link.uplink.get_payload_input_port())
    builder.Connect(link.uplink.get_payload_output_port(),
                    orbit.gate.get_command_input_port())
    builder.Connect(link.uplink.get_sequence_output_port(),
                    orbit.gate.get_command_sequence_input_port())
    builder.Connect(link.uplink.get_payload_output_port(), orbit.resume_count.get_input_port())
    builder.Connect(orbit.telemetry, link.downlink.get_payload_input_port())
    builder.Connect(link.downlink.get_payload_output_port(),
                    ground.operator.get_telemetry_input_port())
    if ground.panel is not None:
        builder.Connect(ground.panel.get_params_override_output_port(),
                        orbit.monitor.get_params_override_input_port())

    log_sink = _add_log(builder, {
        "tip_state_S": orbit.contact.get_tip_state_S_output_port(),
        "cutter_force_T": orbit.contact.get_cutter_force_T_output_port(),
        "monitor_output": orbit.monitor.get_monitor_output_port(),
        "anomaly_truth": orbit.contact.get_anomaly_truth_output_port(),
        "cut_progress": orbit.contact.get_cut_progress_output_port(),
        "gate_latched": orbit.gate.get_latched_output_port(),
        "operator_phase": ground.operator.get_phase_output_port(),
        "uplink_outage": link.uplink.get_link_outage_output_port(),
        "sensor_fault": orbit.sensor.get_fault_truth_output_port(),
    })
    if meshcat is not None:
        _add_visualization(builder, scene_graph, meshcat, seam, scenario, ground, orbit)

    diagram = builder.Build()
    diagram.set_name("teleop_cut" + ("" if monitor_enabled else "_no_monitor"))
    systems = {"operator": ground.operator, "uplink": link.uplink,
               "downlink": link.downlink, "gate": orbit.gate, "controller": orbit.controller,
               "contact": orbit.contact, "ft_sensor": orbit.ft_sensor, "sensor": orbit.sensor,
               "monitor": orbit.monitor,
               "ghost": ground.ghost}  # None when headless
    return TeleopCut(diagram=diagram, plant=plant, scene=scene, seam=seam, scenario=scenario,
                     monitor_params=params, log_sink=log_sink, q0=q0,
                     horizon=scenario.onset_horizon, meshcat=meshcat, systems=systems)


@dataclass
class _Ground:
    operator: ScriptedOperator
    ghost: GroundTaskModel | None  # only with a Meshcat to draw it in
    command: OutputPort  # what goes up the link (the operator's, plus the resume button)
    panel: Any = None  # the live tuning panel, if any


def _add_ground(builder: DiagramBuilder, scenario: Scenario, seam: Seam, q0: np.ndarray,
                params: MonitorParams, live_meshcat, *, ghost: bool = True) -> _Ground:
    """The scripted operator, the optional live panel and (with `ghost`) the ghost of the
    task model."""
    p_W_start = seam.point(scenario.cut.start, 0.0, APPROACH_HEIGHT)
    operator = builder.AddNamedSystem(
        "scripted_operator", ScriptedOperator(cut_plan(scenario, seam, p_W_start),
                                              period=scenario.link.period))
    command = operator.get_command_output_port()
    panel = None
    if live_meshcat is not None:
        from mlicut.systems.meshcat_tuning_panel import MeshcatTuningPanel

        panel = builder.AddNamedSystem("tuning_panel", MeshcatTuningPanel(live_meshcat, params))
        # The resume button adds to the operator's resume counter, before the uplink.
        add = builder.AddNamedSystem("add_resume", Adder(2, CMD_SIZE))
        to_cmd = builder.AddNamedSystem(
            "resume_to_command", MatrixGain(_selector(CMD_SIZE, 1, [(CMD_RESUME, 0)])))
        builder.Connect(panel.get_resume_clicks_output_port(), to_cmd.get_input_port())
        builder.Connect(command, add.GetInputPort("u0"))
        builder.Connect(to_cmd.get_output_port(), add.GetInputPort("u1"))
        command = add.get_output_port()
    ghost_model = None
    if ghost:
        ghost_model = builder.AddNamedSystem("ground_task_model", _ghost_model(q0))
        builder.Connect(command, ghost_model.get_command_input_port())
    return _Ground(operator=operator, ghost=ghost_model, command=command, panel=panel)


@dataclass
class _Link:
    uplink: TeleopChannel
    downlink: TeleopChannel


def _add_link(builder: DiagramBuilder, scenario: Scenario,
              initial_command: np.ndarray) -> _Link:
    """The two delayed channels, the same each way (seeded apart)."""
    link, seed = scenario.link, scenario.seed
    uplink = builder.AddNamedSystem("uplink", TeleopChannel(
        CMD_SIZE, period=link.period, latency=link.latency, jitter=link.jitter,
        loss=link.loss, seed=seed * 2 + 1, timeout=link.timeout,
        initial_payload=initial_command))
    downlink = builder.AddNamedSystem("downlink", TeleopChannel(
        TLM_SIZE, period=link.period, latency=link.latency, jitter=link.jitter,
        loss=link.loss, seed=seed * 2 + 2, timeout=link.timeout))
    return _Link(uplink=uplink, downlink=downlink)


@dataclass
class _Orbit:
    gate: MotionGate
    controller: HybridForceController
    contact: MliContactPlant
    ft_sensor: Diagram  # the fast F/T sensor (mlicut.diagrams.ft_sensor)
    sensor: ForceSensor  # the monitor's 100 Hz samples of the F/T sensor
    monitor: TaskMonitorSystem
    resume_count: MatrixGain  # input: the uplinked command; output: the monitor's reset
    abort: OutputPort  # what stops the robot (the monitor's abort, or never)
    telemetry: OutputPort  # TLM layout, for the downlink


def _add_orbit(builder: DiagramBuilder, plant: MultibodyPlant, scene: SceneHandles, seam: Seam,
               scenario: Scenario, params: MonitorParams, q0: np.ndarray,
               initial_command: np.ndarray, monitor_enabled: bool,
               max_seam_speed: float | None = None) -> _Orbit:
    """The robot side: gate, controller, the MLI contact on the plant, sensor, monitor, and
    the telemetry they send down."""
    gate = builder.AddNamedSystem("motion_gate", MotionGate(
        period=MONITOR_PERIOD, offset=GATE_OFFSET, seam=seam, initial_command=initial_command,
        max_seam_speed=max_seam_speed, command_timeout=COMMAND_TIMEOUT))
    controller = builder.AddNamedSystem("hybrid_force_controller", HybridForceController(
        plant, tip_frame=scene.blade_tip_frame, seam=seam, model_instance=scene.wam,
        control_period=CONTROL_PERIOD, q_posture=q0, excitation=scenario.cut.excitation))
    builder.Connect(gate.get_command_output_port(), controller.get_command_input_port())
    builder.Connect(plant.get_state_output_port(scene.wam),
                    controller.get_estimated_state_input_port())
    builder.Connect(controller.get_actuation_output_port(),
                    plant.get_actuation_input_port(scene.wam))

    contact = builder.AddNamedSystem("mli_contact_plant", MliContactPlant(
        plant=plant, cutter_body_index=scene.cutter_body.index(), p_BT=scene.p_BT,
        R_BT=scene.R_BT, seam=seam, strategy=scenario.cut.strategy,
        material=scenario.material, anomalies=scenario.anomalies,
        seed=scenario.seed, period=PLANT_STEP))
    builder.Connect(plant.get_state_output_port(), contact.get_plant_state_input_port())
    builder.Connect(contact.get_externally_applied_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())

    # The force loop closes on the F/T sensor at the controller's rate. lag=False: the
    # controller, updated at the sensor's instants, already reads the previous sample.
    sensor_spec = scenario.sensor
    ft_sensor = builder.AddSystem(make_ft_sensor(FtSensorParams(
        period=CONTROL_PERIOD, sigma=sensor_spec.noise, bias=sensor_spec.bias, lag=False),
        name="ft_sensor"))
    builder.Connect(contact.get_cutter_force_T_output_port(),
                    ft_sensor.GetInputPort("force_true"))
    ft_measured = ft_sensor.GetOutputPort("force_measured")
    builder.Connect(ft_measured, controller.get_cutter_force_measured_input_port())
    # The monitor's 100 Hz samples of that same signal: the noise and bias are the F/T
    # sensor's, so the ForceSensor adds none (its seed is then unused).
    sensor = builder.AddNamedSystem("force_sensor", ForceSensor(
        period=1.0 / sensor_spec.rate, sigma=0.0, bias=0.0, seed=scenario.seed * 2 + 3,
        faults=SensorFaultSchedule.from_spec(sensor_spec)))
    builder.Connect(ft_measured, sensor.get_cutter_force_T_input_port())

    monitor = builder.AddNamedSystem("task_monitor", TaskMonitorSystem(
        params, period=MONITOR_PERIOD, offset=MONITOR_OFFSET))
    builder.Connect(sensor.get_wrench_measured_output_port(),
                    monitor.get_cutter_wrench_measured_input_port())
    for name in ("sample_time", "sequence"):  # the monitor judges the sensor's health
        builder.Connect(sensor.GetOutputPort(name), monitor.GetInputPort(f"sensor_{name}"))
    # The monitor's speed is the blade's displacement along the seam over its own period
    # (Δs/Δt, as the robot derives it from its joint encoders), not the instantaneous ṡ:
    # sampling ṡ at 100 Hz aliases the blade's chatter against the tape (±20 mm/s swings
    # at 1 mm/s of progress), and the robust detector integrates the speed into the cut
    # front, which the aliased samples sent millimetres astray.
    position = builder.AddNamedSystem(
        "cutter_position", MatrixGain(_selector(1, 6, [(0, 0)])))  # s of tip_state_S
    builder.Connect(contact.get_tip_state_S_output_port(), position.get_input_port())
    speed = builder.AddNamedSystem("cutter_speed", DiscreteDerivative(1, MONITOR_PERIOD))
    builder.Connect(position.get_output_port(), speed.get_input_port())
    builder.Connect(speed.get_output_port(), monitor.get_cutter_speed_input_port())
    resume_count = builder.AddNamedSystem(
        "resume_count", MatrixGain(_selector(1, CMD_SIZE, [(0, CMD_RESUME)])))
    builder.Connect(resume_count.get_output_port(), monitor.get_reset_count_input_port())
    if scenario.cut.excitation:
        builder.Connect(monitor.get_low_observability_output_port(),
                        controller.get_low_observability_input_port())

    # The blade tip in W for the gate and the telemetry: p_W = p_start + R_WS·(s, y, z).
    R_WS = np.array(seam.R_WS())
    tip_W = builder.AddNamedSystem("tip_position_W", AffineSystem(
        np.zeros((0, 0)), np.zeros((0, 6)), np.zeros(0), np.zeros((3, 0)),
        np.hstack((R_WS, np.zeros((3, 3)))), np.array(seam.p_WStart)))
    builder.Connect(contact.get_tip_state_S_output_port(), tip_W.get_input_port())
    builder.Connect(tip_W.get_output_port(), gate.get_tip_position_input_port())
    # Without the monitor the gate never latches: only the ground can stop the cut.
    abort = (monitor.get_abort_output_port() if monitor_enabled else
             builder.AddNamedSystem("no_monitor_abort",
                                    ConstantVectorSource([0.0])).get_output_port())
    builder.Connect(abort, gate.get_abort_input_port())

    telemetry = builder.AddNamedSystem("telemetry", _telemetry_pack(monitor_enabled))
    builder.Connect(monitor.get_monitor_output_port(),
                    telemetry.get_named_input_port("monitor_output"))
    builder.Connect(tip_W.get_output_port(), telemetry.get_named_input_port("tip_position_W"))
    builder.Connect(contact.get_anomaly_truth_output_port(),
                    telemetry.get_named_input_port("anomaly_truth"))
    return _Orbit(gate=gate, controller=controller, contact=contact, ft_sensor=ft_sensor,
                  sensor=sensor,
                  monitor=monitor, resume_count=resume_count, abort=abort,
                  telemetry=telemetry.get_packed_output_port())


def _telemetry_pack(monitor_enabled: bool) -> SignalPack:
    """The TLM layout (systems/signals.py) from the monitor's output, the tip position in W
    and the truth; without a monitor on board there is no condition or abort to downlink."""
    picks: list = [0.0] * TLM_SIZE
    picks[TLM_CONDITION] = ("monitor_output", OUT_CONDITION) if monitor_enabled else 0.0
    picks[TLM_ABORT] = ("monitor_output", OUT_ABORT) if monitor_enabled else 0.0
    picks[TLM_F_T] = ("monitor_output", OUT_F_T)
    picks[TLM_F_N] = ("monitor_output", OUT_F_N)
    picks[TLM_P] = [("tip_position_W", i) for i in range(3)]
    picks[TLM_TRUTH] = ("anomaly_truth", 0)  # the scored kind
    return SignalPack([("monitor_output", OUT_SIZE), ("tip_position_W", 3),
                       ("anomaly_truth", 2)], picks)


def _add_log(builder: DiagramBuilder, sources: dict[str, OutputPort]) -> VectorLogSink:
    """The logged vector in the layout of systems/signals.py's LOG_GROUPS (mlicut.run_log
    writes log.csv from it), sampled every LOG_PERIOD."""
    pack = builder.AddNamedSystem("log_pack", SignalPack.concatenation(
        [(name, len(columns)) for name, columns in LOG_GROUPS]))
    for name, _ in LOG_GROUPS:
        builder.Connect(sources[name], pack.get_named_input_port(name))
    log_sink = LogVectorOutput(pack.get_packed_output_port(), builder, LOG_PERIOD)
    log_sink.set_name("log")
    return log_sink


def _add_visualization(builder: DiagramBuilder, scene_graph, meshcat, seam: Seam,
                       scenario: Scenario, ground: _Ground, orbit: _Orbit) -> None:
    """Meshcat: the scene, the ghost of the ground's task model, the overlay."""
    meshcat.Delete()
    # Look at the seam from beside the arm, slightly above: arm, panel and label in view.
    target = np.array(seam.point(0.5 * seam.length))
    camera = target + np.array([-0.35, -1.5, 0.55])
    meshcat.SetCameraPose(camera, target)
    # The ghost's translucent colours must be set before the visualizer is added.
    ghost_pose = _make_ghost(builder, scene_graph)
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(
        publish_period=1 / 32, role=Role.kIllustration, prefix="scene"))
    builder.Connect(ground.ghost.get_ghost_positions_output_port(), ghost_pose.get_input_port())
    cut_length = (scenario.cut.start + scenario.cut.length if scenario.cut.length > 0
                  else seam.length)
    overlay = builder.AddNamedSystem("meshcat_overlay", MeshcatOverlay(
        meshcat, seam, cut_length=cut_length, cut_start=scenario.cut.start, viewpoint=camera))
    contact = orbit.contact
    builder.Connect(orbit.monitor.get_monitor_output_port(),
                    overlay.get_monitor_output_input_port())
    builder.Connect(orbit.monitor.get_condition_output_port(), overlay.get_condition_input_port())
    builder.Connect(orbit.abort, overlay.get_abort_input_port())
    builder.Connect(contact.get_tip_state_S_output_port(), overlay.get_tip_state_input_port())
    builder.Connect(contact.get_cutter_force_T_output_port(),
                    overlay.get_cutter_force_input_port())
    builder.Connect(contact.get_cut_progress_output_port(),
                    overlay.get_cut_progress_input_port())


def _ghost_model(q0: np.ndarray) -> GroundTaskModel:
    """The ground's kinematic model of the arm (its own plant: the ground has no robot)."""
    kin = MultibodyPlant(0.0)
    add_arm_and_cutter(kin)
    kin.Finalize()
    tip = kin.GetFrameByName("blade_tip")
    # 25 Hz: the ghost is for the operator's eyes (the display rate), not for control.
    return GroundTaskModel(kin, tip, q0=q0, R_WT_des=_tip_rotation(kin, tip, q0),
                           period=GHOST_PERIOD)


def _tip_rotation(plant: MultibodyPlant, tip, q: np.ndarray):
    """Orientation of the blade tip in W at configuration q."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return tip.CalcPoseInWorld(context).rotation()
