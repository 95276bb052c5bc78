<?xml version="1.0"?>
<!--
  HL-APF swarm dialect.

  Everything standard MAVLink already says is said with common.xml (HEARTBEAT,
  GLOBAL_POSITION_INT, COMMAND_INT/COMMAND_LONG/COMMAND_ACK, the mission protocol,
  parameters). The messages below carry only what no standard message can: the
  search planner's knowledge (detections, threats, priors), its status, and the
  lockstep clock of the networked simulator.

  Rules for this file:
  - ids 60100..60199 (private range);
  - MAVLink 2 only (ids above 255 cannot be sent in MAVLink 1);
  - broadcast style: no target_system/target_component fields, so MAVProxy and
    mavlink-router forward the messages to every link even though they cannot
    decode them;
  - reports carry the reporting vehicle's system id (vehicle_id) in the payload,
    so the ground station can relay a report verbatim under its own system id;
  - lat/lon as int32 degE7, like GLOBAL_POSITION_INT, where the value is a
    record; as double degrees where it enters the planners' knowledge (threat
    centres, priors) or a ground station's decision (field magnitude), so
    that both sides hold the same float;
  - every message of a lockstep mission carries its mission_id, so a late
    packet of an earlier run cannot enter this one.
  Changing a field changes the message's CRC_EXTRA: every party must be rebuilt.
-->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="HLAPF_ASSIGNMENT_STATE">
      <description>Where a vehicle stands with respect to the cloud server's sub-area assignment.</description>
      <entry value="0" name="HLAPF_ASSIGNMENT_STATE_NONE">
        <description>No assignment: the onboard planner searches on its own.</description>
      </entry>
      <entry value="1" name="HLAPF_ASSIGNMENT_STATE_ACTIVE">
        <description>Flying towards the assigned sub-area.</description>
      </entry>
      <entry value="2" name="HLAPF_ASSIGNMENT_STATE_RELEASED_ARRIVED">
        <description>Assignment released this step: the vehicle arrived at the sub-area.</description>
      </entry>
      <entry value="3" name="HLAPF_ASSIGNMENT_STATE_RELEASED_THREAT">
        <description>Assignment released this step: the sub-area centre lies inside a known threat.</description>
      </entry>
    </enum>
    <enum name="HLAPF_PLANNER">
      <description>Which planner the swarm runs in a mission.</description>
      <entry value="0" name="HLAPF_PLANNER_IAPF">
        <description>Improved artificial potential field, onboard only, no cloud server.</description>
      </entry>
      <entry value="1" name="HLAPF_PLANNER_HL_APF">
        <description>Hybrid-layered APF: onboard IAPF plus the cloud server's sub-area assignments.</description>
      </entry>
      <entry value="2" name="HLAPF_PLANNER_HAPF_ACO">
        <description>Baseline: APF with ant-colony pheromone.</description>
      </entry>
      <entry value="3" name="HLAPF_PLANNER_HORIZON">
        <description>Receding-horizon search onboard plus the cloud server's matching of idle vehicles to unsearched blocks (hlapf-gcs, docs/planners.md).</description>
      </entry>
    </enum>
    <enum name="HLAPF_HEADING_SECTOR">
      <description>Grid heading: index of the 45-degree sector counter-clockwise from east (x east, y north).</description>
      <entry value="0" name="HLAPF_HEADING_SECTOR_E">
        <description>East (+x).</description>
      </entry>
      <entry value="1" name="HLAPF_HEADING_SECTOR_NE">
        <description>North-east (+x, +y).</description>
      </entry>
      <entry value="2" name="HLAPF_HEADING_SECTOR_N">
        <description>North (+y).</description>
      </entry>
      <entry value="3" name="HLAPF_HEADING_SECTOR_NW">
        <description>North-west (-x, +y).</description>
      </entry>
      <entry value="4" name="HLAPF_HEADING_SECTOR_W">
        <description>West (-x).</description>
      </entry>
      <entry value="5" name="HLAPF_HEADING_SECTOR_SW">
        <description>South-west (-x, -y).</description>
      </entry>
      <entry value="6" name="HLAPF_HEADING_SECTOR_S">
        <description>South (-y).</description>
      </entry>
      <entry value="7" name="HLAPF_HEADING_SECTOR_SE">
        <description>South-east (+x, -y).</description>
      </entry>
    </enum>
    <enum name="HLAPF_VEHICLE_FLAGS" bitmask="true">
      <description>Vehicle state bits in planner status and swarm position reports.</description>
      <entry value="1" name="HLAPF_VEHICLE_FLAGS_ALIVE">
        <description>The vehicle is alive and taking part in the search.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="60100" name="HLAPF_TARGET_DETECTION">
      <description>A vehicle's sensor saw a target in this step. One message per target seen; the ground station relays one detection per target found in the step (the first in UAV order) to the swarm unchanged.</description>
      <field type="uint32_t" name="mission_id">Mission this report belongs to (from HLAPF_MISSION_START).</field>
      <field type="uint32_t" name="step">Lockstep step (iteration) in which the target was seen.</field>
      <field type="uint8_t" name="vehicle_id">System id of the vehicle that saw the target.</field>
      <field type="uint16_t" name="target_id">Target identifier (index in the scenario).</field>
      <field type="int32_t" name="lat" units="degE7">Latitude (WGS84) of the target where it was seen.</field>
      <field type="int32_t" name="lon" units="degE7">Longitude (WGS84) of the target where it was seen.</field>
    </message>
    <message id="60101" name="HLAPF_THREAT_DETECTION">
      <description>A vehicle's sensor touched a threat disc in this step. One message per threat sensed; from then on the threat is known to the whole swarm.</description>
      <field type="uint32_t" name="mission_id">Mission this report belongs to (from HLAPF_MISSION_START).</field>
      <field type="uint32_t" name="step">Lockstep step in which the threat was sensed.</field>
      <field type="uint8_t" name="vehicle_id">System id of the vehicle that sensed the threat.</field>
      <field type="uint16_t" name="threat_id">Threat identifier (index in the scenario).</field>
      <field type="double" name="lat" units="deg">Latitude (WGS84) of the threat's centre; double so that every receiver rounds it to the same planner position.</field>
      <field type="double" name="lon" units="deg">Longitude (WGS84) of the threat's centre.</field>
      <field type="double" name="radius" units="m">Radius of the threat disc.</field>
    </message>
    <message id="60102" name="HLAPF_PLANNER_STATUS">
      <description>The onboard planner's state after a step: what the cloud server needs for its priority function and assignment bookkeeping, which no standard message carries.</description>
      <field type="uint32_t" name="mission_id">Mission this status belongs to (from HLAPF_MISSION_START).</field>
      <field type="uint32_t" name="step">Lockstep step this status belongs to.</field>
      <field type="uint8_t" name="vehicle_id">System id of the reporting vehicle.</field>
      <field type="uint16_t" name="cell_x">Grid cell index along x (east) of the vehicle.</field>
      <field type="uint16_t" name="cell_y">Grid cell index along y (north) of the vehicle.</field>
      <field type="uint8_t" name="heading" enum="HLAPF_HEADING_SECTOR">Grid heading sector, 0..7 counter-clockwise from east.</field>
      <field type="double" name="field_magnitude">Magnitude of the planner's potential-field force (dimensionless), used by the cloud server's priority function; double so that the priority (eq. 13) equals the in-process simulator's.</field>
      <field type="uint8_t" name="assignment_state" enum="HLAPF_ASSIGNMENT_STATE">Assignment state.</field>
      <field type="int16_t" name="assignment_subarea" invalid="-1">Index of the assigned sub-area, -1 for none.</field>
      <field type="uint8_t" name="detections">Number of HLAPF_TARGET_DETECTION messages the vehicle sent for this step, so the receiver knows when it has them all.</field>
      <field type="uint8_t" name="threats">Number of HLAPF_THREAT_DETECTION messages the vehicle sent for this step.</field>
      <field type="uint8_t" name="flags" enum="HLAPF_VEHICLE_FLAGS" display="bitmask">Vehicle state bits.</field>
      <field type="uint8_t" name="move_tier" invalid="255">Constraint tier of this step's move (0 = the best tier), 255 when the vehicle did not move (step 0, or not alive).</field>
    </message>
    <message id="60103" name="HLAPF_TICK">
      <description>Lockstep clock from the ground station: vehicles may run step `step` of mission `mission_id`. Repeated until every vehicle has reported the step.</description>
      <field type="uint32_t" name="step">Step the vehicles may run now.</field>
      <field type="uint32_t" name="mission_id">Mission this tick belongs to (from HLAPF_MISSION_START); vehicles ignore ticks of other missions.</field>
      <field type="uint16_t" name="states">Number of HLAPF_SWARM_STATE relays of the previous step the ground station sent (0 for step 0); a vehicle runs the step only when it holds exactly these.</field>
      <field type="uint16_t" name="detections">Number of HLAPF_TARGET_DETECTION relays of the previous step (one per target found then).</field>
      <field type="uint16_t" name="threats">Number of HLAPF_THREAT_DETECTION relays of the previous step (one per threat sensed then).</field>
    </message>
    <message id="60104" name="HLAPF_MISSION_START">
      <description>Starts a search mission: everything a vehicle needs to run its planner in lockstep with the others and to check it has the same scenario as the ground station.</description>
      <field type="uint32_t" name="mission_id">Identifier of this mission run, echoed by ticks and priors.</field>
      <field type="uint64_t" name="seed">Root seed of the run.</field>
      <field type="uint32_t" name="steps">Number of steps (iterations) of the mission.</field>
      <field type="uint8_t" name="planner" enum="HLAPF_PLANNER">Planner to run.</field>
      <field type="uint8_t[32]" name="scenario_hash">SHA-256 of the canonical scenario; a vehicle with another scenario must refuse to fly.</field>
      <field type="uint16_t" name="uav_count">Number of UAVs in the swarm, across every network.</field>
      <field type="uint8_t" name="first_sysid">System id of the first vehicle of every network; a network's vehicles have consecutive ids from it.</field>
      <field type="uint8_t" name="network_size">UAVs per MAVLink network: UAV u (0-based) of the swarm is system id first_sysid + u mod network_size in network u div network_size (each network a ground-station link of its own). A swarm in one network has network_size = uav_count (at most 254).</field>
    </message>
    <message id="60105" name="HLAPF_TARGET_PRIOR">
      <description>Prior information about one target, sent by the ground station before the first tick. Unknown quantities are NaN.</description>
      <field type="uint32_t" name="mission_id">Mission this prior belongs to.</field>
      <field type="uint16_t" name="target_id">Target identifier (index in the scenario).</field>
      <field type="uint8_t" name="index">Index of this prior in the set, 0..count-1.</field>
      <field type="uint8_t" name="count">Number of priors in the set, so a receiver knows when it has all.</field>
      <field type="double" name="lat" units="deg">Latitude (WGS84) of the target's known start position; double so that every receiver rounds it to the same planner position.</field>
      <field type="double" name="lon" units="deg">Longitude (WGS84) of the target's known start position.</field>
      <field type="double" name="speed" units="m/s" invalid="NaN">Known ground speed, NaN when unknown.</field>
      <field type="double" name="heading" units="rad" invalid="NaN">Known heading, counter-clockwise from east (x east, y north), NaN when unknown.</field>
      <field type="double" name="value">Value of the target for the search (weight in the targets-found metric).</field>
    </message>
    <message id="60107" name="HLAPF_SWARM_STATE">
      <description>The grid state of up to 24 consecutive UAVs of the swarm after a step (position, heading, alive, cloud-server goal), relayed by the ground station to every vehicle so that all decide from the same snapshot; the swarm's state is ceil(uav_count / 24) of them. Grid cells rather than GLOBAL_POSITION_INT because the planner works on cells, and a cell computed from a rounded lat/lon could differ between parties. One message per 24 UAVs, not one per UAV, so that a step's relays cost O(N) across the swarm.</description>
      <field type="uint32_t" name="mission_id">Mission this relay belongs to (from HLAPF_MISSION_START).</field>
      <field type="uint32_t" name="step">Lockstep step this state belongs to.</field>
      <field type="uint16_t" name="first_uav">Index in the swarm (0-based, across every network) of the UAV of entry 0.</field>
      <field type="uint8_t" name="count">Entries used, 1..24; UAVs first_uav .. first_uav + count - 1.</field>
      <field type="uint16_t[24]" name="cell_x">Grid cell index along x (east) of each UAV.</field>
      <field type="uint16_t[24]" name="cell_y">Grid cell index along y (north) of each UAV.</field>
      <field type="uint16_t[24]" name="goal_x" invalid="65535">Grid cell index along x of each UAV's cloud-server goal for the next step (the centre cell of its assigned sub-area), 65535 for none. Every vehicle needs every goal: a move is resolved against the moves of the vehicles near it (constraint C_c), which depend on their goals.</field>
      <field type="uint16_t[24]" name="goal_y" invalid="65535">Grid cell index along y of that goal, 65535 for none.</field>
      <field type="uint8_t[24]" name="state">Bits 0-2: the grid heading sector (HLAPF_HEADING_SECTOR); bit 3: alive (the UAV is alive and taking part in the search).</field>
    </message>
    <message id="60108" name="HLAPF_SQUADRON_STATUS">
      <description>HLAPF_PLANNER_STATUS of up to 12 vehicles that share one MAVLink endpoint (the vehicles of one process, `vehicles run --count`) after a step: one message where PLANNER_STATUS would be one per vehicle, so that a step's reports cost a few messages per process, not one per vehicle. Entry i is vehicle vehicle_id[i]'s status, field for field as in HLAPF_PLANNER_STATUS (state packs its heading and alive bit as HLAPF_SWARM_STATE does); its HLAPF_TARGET_DETECTION and HLAPF_THREAT_DETECTION messages are still its own. Sent from the system id of one of the vehicles it reports; the ground station accepts an entry only for a vehicle it knows at the address the message came from.</description>
      <field type="uint32_t" name="mission_id">Mission this status belongs to (from HLAPF_MISSION_START).</field>
      <field type="uint32_t" name="step">Lockstep step this status belongs to.</field>
      <field type="uint8_t" name="count">Entries used, 1..12.</field>
      <field type="uint8_t[12]" name="vehicle_id">System id of each reporting vehicle.</field>
      <field type="uint16_t[12]" name="cell_x">Grid cell index along x (east) of each vehicle.</field>
      <field type="uint16_t[12]" name="cell_y">Grid cell index along y (north) of each vehicle.</field>
      <field type="uint8_t[12]" name="state">Bits 0-2: the grid heading sector (HLAPF_HEADING_SECTOR); bit 3: alive (HLAPF_VEHICLE_FLAGS_ALIVE).</field>
      <field type="double[12]" name="field_magnitude">Magnitude of each planner's potential-field force (dimensionless), as in HLAPF_PLANNER_STATUS.</field>
      <field type="uint8_t[12]" name="assignment_state">Assignment state of each vehicle (HLAPF_ASSIGNMENT_STATE).</field>
      <field type="int16_t[12]" name="assignment_subarea" invalid="-1">Index of each vehicle's assigned sub-area, -1 for none.</field>
      <field type="uint8_t[12]" name="detections">Number of HLAPF_TARGET_DETECTION messages each vehicle sent for this step.</field>
      <field type="uint8_t[12]" name="threats">Number of HLAPF_THREAT_DETECTION messages each vehicle sent for this step.</field>
      <field type="uint8_t[12]" name="move_tier" invalid="255">Constraint tier of each vehicle's move this step (0 = the best tier), 255 when it did not move.</field>
    </message>
    <message id="60110" name="HLAPF_REJOIN">
      <description>The ground station re-admits a vehicle that was out of the mission (its link was lost) from step `step` on. Sent to that vehicle only, first in a bundle holding the relays of every step it missed, each followed by the HLAPF_TICK that counts them: the vehicle absorbs them without running those steps (it was out of them), takes the cell and heading below as its own (the ground station recorded it there since), drops its assignment, and runs step `step` with the others.</description>
      <field type="uint32_t" name="mission_id">Mission this belongs to (from HLAPF_MISSION_START).</field>
      <field type="uint32_t" name="step">The step the vehicle runs again, with the others.</field>
      <field type="uint8_t" name="vehicle_id">System id of the vehicle re-admitted (several vehicles may share an address behind a bridge).</field>
      <field type="uint32_t" name="out_step">The first step the vehicle was out of; the relays resent start at step out_step - 1.</field>
      <field type="uint16_t" name="cell_x">Grid cell index along x (east) the ground station recorded the vehicle at while it was out (its cell of step out_step - 1).</field>
      <field type="uint16_t" name="cell_y">Grid cell index along y (north) of that cell.</field>
      <field type="uint8_t" name="heading" enum="HLAPF_HEADING_SECTOR">Grid heading sector recorded with that cell.</field>
    </message>
  </messages>
</mavlink>
