"""The scenario model: frozen, keyword-only dataclasses, one per YAML section.

A `Scenario` is plain data. It is built and validated in one place
(`scenarios.load`); nothing here reads files. Units are in the names: `_km`,
`_m_s`, `_rad`, `_deg`, `_s`. Grid cells are integer indices `(ix, iy)` with
`ix` east and `iy` north from the south-west corner; cell `(ix, iy)` has its
centre at `((ix + 0.5) * cell_km_x, (iy + 0.5) * cell_km_y)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

KnownField = Literal["position", "speed", "heading"]
StartEdge = Literal["south", "north", "west", "east"]
PartValueMode = Literal["mean", "sum"]
SrpDecayUnit = Literal["period", "iteration"]
LucMode = Literal["fixed", "uncertainty"]
PriorExpiry = Literal["never", "searched"]
HeadingModel = Literal["random_walk", "fixed"]
SeparationRule = Literal["step", "snapshot"]
UrpStencil = Literal["uav", "field"]


@dataclass(frozen=True, kw_only=True)
class Origin:
    """Geodetic position of the area's south-west corner (WGS84)."""

    lat_deg: float
    """Latitude of the south-west corner, degrees."""
    lon_deg: float
    """Longitude of the south-west corner, degrees."""
    alt_m: float
    """Altitude of the ground at the origin above the WGS84 ellipsoid, metres."""


@dataclass(frozen=True, kw_only=True)
class Area:
    """The mission area D and its grid (Sect. 2.1, Fig. 1)."""

    size_km_x: float
    """Extent of the area towards east, km."""
    size_km_y: float
    """Extent of the area towards north, km."""
    cells_x: int
    """Number of grid columns N_x."""
    cells_y: int
    """Number of grid rows N_y."""

    @property
    def cell_km_x(self) -> float:
        """Cell width L_x, km."""
        return self.size_km_x / self.cells_x

    @property
    def cell_km_y(self) -> float:
        """Cell height L_y, km."""
        return self.size_km_y / self.cells_y


@dataclass(frozen=True, kw_only=True)
class TargetSpec:
    """One target of Table 1 and what the swarm knows of it beforehand."""

    id: int
    """Target label (Table 1)."""
    start_km: tuple[float, float]
    """Start position (x east, y north), km."""
    speed_m_s: float | None
    """Speed, m/s; None means drawn at random per run (Table 1 'Random')."""
    heading_rad: float | None
    """Heading, radians counter-clockwise from east; None means random per run."""
    known: frozenset[KnownField]
    """Which of position, speed and heading the swarm knows as a prior (Sect. 3.1)."""
    value: float = 1.0
    """Target value v_i of eq. (1); scales the attraction gain of eq. (5)."""

    @property
    def has_prior(self) -> bool:
        """True when the swarm knows at least the start position."""
        return "position" in self.known


@dataclass(frozen=True, kw_only=True)
class ThreatSpec:
    """One circular threat (no-fly zone) of Table 2."""

    id: int
    """Threat label (Table 2)."""
    centre_km: tuple[float, float]
    """Centre (x east, y north), km."""
    radius_km: float
    """Radius R_l of constraint C_r, km."""


@dataclass(frozen=True, kw_only=True)
class TargetMotion:
    """How targets with a random speed or heading draw them (MODEL-NOTES)."""

    random_speed_min_m_s: float
    """Lower bound of a random target speed, m/s."""
    random_speed_max_m_s: float
    """Upper bound of a random target speed, m/s."""
    heading_model: HeadingModel = "random_walk"
    """How a target whose heading is random (Table 1 'Random') moves: `random_walk` draws
    a new uniform heading each iteration (with `heading_redraw_probability`), `fixed`
    flies the heading drawn at the start in a straight line. Targets reflect at the borders."""
    heading_redraw_probability: float = 1.0
    """Under `random_walk`, the probability that a target draws a new heading at an iteration
    (1: every iteration; 0: never, the straight lines of `fixed` up to rounding)."""


@dataclass(frozen=True, kw_only=True)
class UavSpec:
    """The isomorphic UAVs of the swarm (Sect. 3.1)."""

    count: int
    """Number of UAVs N_V."""
    speed_m_s: float
    """Airspeed, m/s; with dt_s it makes one cell per iteration in the paper."""
    max_turn_deg: float
    """Maximum heading change per iteration, phi_max (constraint C_m); a multiple of 45."""
    sensor_radius_km: float
    """Detection radius R for targets and threats, km."""
    min_separation_km: float
    """Minimum safe distance d_min between UAVs (constraint C_c), km."""
    start_edge: StartEdge
    """Edge along which the UAVs start, evenly spaced, heading into the area."""
    start_cells: tuple[tuple[int, int], ...] | None
    """Explicit start cells, one per UAV; overrides start_edge when given."""
    altitude_m: float
    """Flight altitude above the origin for the MAVLink side, metres."""
    separation_rule: SeparationRule = "step"
    """How constraint C_c (d_min) is kept: `step`, among the moves of one iteration (no two
    UAVs end within d_min; conflicts resolved in system-id order); `snapshot`, each move keeps
    d_min from the other UAVs' positions before the iteration (release 0.1)."""


@dataclass(frozen=True, kw_only=True)
class IapfParams:
    """Parameters of the improved APF of Sect. 2.2 (eqs. 5-10, 15)."""

    k_att: float
    """Target attraction constant k_att of eq. (5), multiplied by the target value."""
    l_uc_km: float | None
    """Uncertainty range L_uc of eq. (5), km; None means the sensor radius R."""
    l_uc_mode: LucMode
    """`fixed`: L_uc as above; `uncertainty`: grows by how far the target may have moved."""
    prior_expiry: PriorExpiry
    """`never`: a prior attracts until its target is found; `searched`: until some UAV's
    detection disc has held its predicted position (then it also counts as used for CS_ACT)."""
    l_max_km: float | None
    """Maximum attraction range L_max, km; None means eq. (6)."""
    k_srp: float
    """Search repulsion constant k_srp of eq. (8) (Table 3)."""
    beta: float
    """Time decay factor beta of eq. (8) (Table 3)."""
    n_srp: int | None
    """Interval N_srp of eq. (7), iterations; None means sqrt((N_x + N_y) / 2)."""
    srp_decay_unit: SrpDecayUnit
    """Unit of the age t in e^(-beta t): N_srp periods or iterations."""
    l_srp1_km: float
    """Uncertainty range L_srp1 of eq. (8), km."""
    l_srp2_km: float
    """Maximum range L_srp2 of eq. (8), km."""
    k_trp: float
    """Threat repulsion constant k_trp of eq. (9) (Table 3)."""
    d_max_km: float
    """Radius of action d_max of eq. (9), measured from the threat's edge, km (Table 3)."""
    d0_km: float
    """Minimum safe distance d_0 of eq. (9), km."""
    threat_distance_floor_km: float
    """Smallest edge distance used in eq. (9), so the field stays finite, km."""
    urp_b: float
    """Constant b of the UAV repulsion eq. (10)."""
    urp_c_km: float
    """Constant c of the UAV repulsion eq. (10), km."""
    urp_range_km: float
    """No UAV repulsion beyond this distance, km."""
    urp_distance_margin_km: float
    """Distances below d_min + margin are clamped there in eq. (10), which is singular at d_min."""
    urp_stencil: UrpStencil = "uav"
    """Where eq. (15)'s 9-cell stencil takes eq. (10) from: `uav`, the force between the
    UAVs at the UAV's own cell, the same at all 9 cells; `field`, evaluated at each cell
    (release 0.1)."""
    decision_std_limit_deg: float | None
    """Threshold of std(F_i) in eq. (15), degrees; None means phi_max / 2."""


@dataclass(frozen=True, kw_only=True)
class CsParams:
    """Parameters of the cloud server's layered scheduling (Sect. 2.3-2.4)."""

    partitions: int
    """The area is split into N x N sub-areas (Sect. 2.3.1)."""
    s_map_infimum: float
    """inf(s_map) of Algorithm 1 (Table 3)."""
    tau: float
    """Time decay factor tau of the search map, Algorithm 1 (Table 3)."""
    gamma: float
    """Threat search-map constant gamma, Algorithm 1 (Table 3)."""
    w_p0: float
    """Search-map coefficient W_p0 of eq. (13) (Table 3)."""
    w_p1: float
    """Distance coefficient W_p1 of eq. (13), per km (Table 3)."""
    w_p2: float
    """Field coefficient W_p2 of eq. (13) (Table 3)."""
    part_value: PartValueMode
    """eq. (12) as the mean (default) or the sum of s_map over a sub-area."""
    n_cool: int
    """Cool-down N_cool after a release, iterations (Sect. 2.3.4)."""
    use_activation: bool
    """CS_ACT mechanism on: the CS waits until few prior targets are left (Table 4)."""
    use_cooldown: bool
    """Assignment cool-down on (Table 4)."""
    activation_remaining_targets: int
    """CS_ACT latches on when at most this many prior targets are undetected (Sect. 2.3.5)."""
    arrival_radius_km: float | None
    """A UAV has arrived within this distance of the centre, km; None means R."""
    max_assignments_per_step: int
    """How many ready UAVs the CS may assign in one iteration."""


@dataclass(frozen=True, kw_only=True)
class AcoParams:
    """Parameters of the reconstructed HAPF-ACO baseline (ref. [24], MODEL-NOTES)."""

    p_detect: float
    """Probability of detection P_D of the TPM update."""
    p_false: float
    """False-alarm probability P_F of the TPM update."""
    diffusion: float
    """Fraction of a cell's TPM mass that moves to its 8 neighbours per iteration."""
    prior_mass: float
    """Initial TPM probability in the disc of radius R around a prior target."""
    background: float
    """Initial TPM probability elsewhere."""
    tau0: float
    """Pheromone rest level tau_0."""
    rho: float
    """Pheromone evaporation rate towards tau_0 per iteration."""
    xi: float
    """Pheromone reduction on searched cells per iteration."""
    tau_min: float
    """Pheromone floor."""
    alpha: float
    """Pheromone exponent of the transition rule."""
    beta: float
    """Heuristic exponent of the transition rule."""
    q0: float
    """ACS exploitation probability q_0."""
    epsilon: float
    """Offset eps keeping the heuristic positive."""
    k_att: float
    """TPM attraction constant."""
    attraction_threshold: float
    """Only cells with TPM probability above this attract."""
    attraction_range_km: float
    """TPM cells farther than this do not attract, km."""


@dataclass(frozen=True, kw_only=True)
class HorizonParams:
    """Parameters of the horizon planner (docs/planners.md): onboard search, ground matching."""

    depth: int
    """Moves looked ahead by the onboard search (3^depth paths per UAV and step)."""
    discount: float
    """Weight of move t of a path is discount^t: near gains count more than far ones."""
    cell_value: float
    """Value of a cell never searched and outside the known threats (the coverage term)."""
    target_value: float
    """Value of one expected target, in cells: prior probability mass is worth this much."""
    prior_spread_km: float
    """Standard deviation of a prior's position at the time it was given, km."""
    claim_steps: int
    """Moves of another UAV's straight course whose discs count as its claim."""
    claim_factor: float
    """Share of its value a cell claimed by another UAV keeps (1: no coordination)."""
    goal_value_per_km: float
    """Value of each km a path's last cell gains on the UAV's ground-station goal."""
    block_km: float
    """Side of the square blocks the ground station matches UAVs to, km."""
    idle_value: float
    """A UAV without a goal whose best path is worth less than this is idle (matched)."""
    min_block_cells: int
    """A block with fewer unsearched cells than this is not worth a trip (nor keeping a goal)."""
    distance_offset_km: float
    """d_0 of the matching's gain: a block's unsearched cells / (distance + d_0)."""


@dataclass(frozen=True, kw_only=True)
class Failure:
    """UAVs disabled during the mission (Sect. 3.5)."""

    count: int
    """How many UAVs fail; which ones is drawn from the run's seed."""
    step: int
    """Iteration at which they fail."""


@dataclass(frozen=True, kw_only=True)
class Outage:
    """One UAV out of the mission for a while, then back (a lost link that returns).

    From `step` to `back - 1` the UAV is out as a failed one is (reported not
    alive at its last cell, its assignment released); from `back` on it flies
    again from that cell and heading, holding the swarm's knowledge, without an
    assignment. docs/model.md, "Outages and rejoins"; `gcs serve` re-admits a
    vehicle that comes back after its link was lost in exactly this way.
    """

    uav: int
    """UAV index (system id minus the first system id)."""
    step: int
    """First iteration it is out."""
    back: int
    """First iteration it is in again."""


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A whole mission: area, truth, swarm and every planner parameter."""

    name: str
    """Scenario name (file stem or the YAML `name`)."""
    origin: Origin
    """Geodetic origin of the grid."""
    area: Area
    """Mission area and grid."""
    dt_s: float
    """Length of one iteration (decision step), seconds."""
    steps: int
    """Number of iterations N_max."""
    targets: tuple[TargetSpec, ...]
    """Targets (Table 1)."""
    target_motion: TargetMotion
    """Random speed range for targets."""
    threats: tuple[ThreatSpec, ...]
    """Threats (Table 2)."""
    uavs: UavSpec
    """The swarm."""
    iapf: IapfParams
    """Onboard planner parameters."""
    cs: CsParams
    """Cloud-server parameters."""
    aco: AcoParams
    """HAPF-ACO baseline parameters."""
    horizon: HorizonParams
    """Horizon planner parameters (docs/planners.md)."""
    failures: tuple[Failure, ...] = field(default=())
    """UAV failures to inject."""
    outages: tuple[Outage, ...] = field(default=())
    """UAVs out of the mission for a while, then back. Left out of the scenario's hash
    when empty, so that every scenario without one keeps its hash."""

    @property
    def prior_targets(self) -> tuple[TargetSpec, ...]:
        """Targets with prior information (Sect. 3.1: targets 1-12)."""
        return tuple(t for t in self.targets if t.has_prior)

    @property
    def max_turn_steps(self) -> int:
        """phi_max in 45-degree heading steps."""
        return round(self.uavs.max_turn_deg / 45.0)

    @property
    def sensor_radius_km(self) -> float:
        """Detection radius R, km."""
        return self.uavs.sensor_radius_km

    @property
    def l_uc_km(self) -> float:
        """L_uc of eq. (5): the configured value or R."""
        return self.iapf.l_uc_km if self.iapf.l_uc_km is not None else self.sensor_radius_km

    @property
    def l_max_km(self) -> float:
        """L_max, eq. (6): N_max / N_T,known + 2R unless configured."""
        if self.iapf.l_max_km is not None:
            return self.iapf.l_max_km
        n_known = max(1, len(self.prior_targets))
        return self.steps / n_known + 2.0 * self.sensor_radius_km  # eq. (6)

    @property
    def n_srp(self) -> int:
        """N_srp of eq. (7): configured or sqrt((N_x + N_y) / 2)."""
        if self.iapf.n_srp is not None:
            return self.iapf.n_srp
        return max(1, round(math.sqrt((self.area.cells_x + self.area.cells_y) / 2.0)))

    @property
    def decision_std_limit_rad(self) -> float:
        """Threshold of eq. (15): configured or phi_max / 2."""
        deg = self.iapf.decision_std_limit_deg
        return math.radians(deg if deg is not None else self.uavs.max_turn_deg / 2.0)

    @property
    def arrival_radius_km(self) -> float:
        """Arrival radius at a sub-area centre: configured or R."""
        r = self.cs.arrival_radius_km
        return r if r is not None else self.sensor_radius_km
