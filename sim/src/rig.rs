//! The simulated rig: the plant, three driver nodes running the real firmware logic, and their CAN ports.
//!
//! The nodes are `pamrig_node_fw::Node`s, the same code as on the MCU;
//! only their transducers and valves are the plant's. Each node has its own
//! [`Transport`] (a virtual-bus endpoint in process, or a SocketCAN socket),
//! as each board has its own CAN controller.
//!
//! In lockstep the plant advances exactly one SYNC period each time a SYNC
//! arrives: the run is deterministic and as fast as the CPU allows. In real
//! time it advances with the wall clock.

use pamrig_node_fw::config::{ChamberModel, NodeConfig};
use pamrig_node_fw::node::{Node, SensorFault};
use pamrig_node_fw::pwm::PwmConfig;
use pamrig_protocol::embedded_can::Id;
use pamrig_protocol::{MessageKind, NodeId};
use socketcan::{CanAnyFrame, EmbeddedFrame};

use crate::bus::{VirtualBus, WireTiming};
use crate::node_storage::FileStorage;
use crate::params::{Model, PlantFile, ValveMode};
use crate::plant::{Plant, ValveCommand};
use crate::program_store::{FirmwareFileError, NodeFirmware, dev_public_key};
use crate::transport::{Transport, TransportError};

mod lss;

pub use lss::node_serials;

/// A node configuration from the nominal model of a plant file: the node
/// knows the nominal chamber and valves, never the truth.
pub fn node_config(model: &Model, node: NodeId) -> NodeConfig {
    let mut c = NodeConfig::new(node);
    let m = &model.muscle;
    let air = &model.air;
    c.chamber = ChamberModel {
        volume_m3: m.volume_m3.map(|v| v as f32),
        dead_volume_m3: m.dead_volume_m3 as f32,
        polytropic_index: air.polytropic_index as f32,
        gas_constant_j_kg_k: air.gas_constant_j_kg_k as f32,
        temperature_k: air.temperature_k as f32,
        atmosphere_pa: air.atmosphere_pa as f32,
        supply_pa_gauge: air.supply_pa_gauge as f32,
        sonic_conductance_m3_s_pa: model.valve.sonic_conductance_m3_s_pa as f32,
        critical_ratio: model.valve.critical_ratio as f32,
    };
    let us = |s: f64| (s * 1e6).round() as u32;
    let (on, off) = (us(model.valve.on_delay_s), us(model.valve.off_delay_s));
    c.pwm = PwmConfig {
        period_us: us(model.valve.pwm_period_s),
        min_pulse_us: on.max(off),
        on_delay_us: on,
        off_delay_us: off,
        reversal_dead_time_us: off.saturating_sub(on) + 500,
    };
    c
}

/// The rig's three node ids, checked when compiling.
#[allow(clippy::panic)]
const RIG_NODES: [NodeId; 3] = {
    let (Some(a), Some(b), Some(c)) = (NodeId::new(1), NodeId::new(2), NodeId::new(3)) else {
        panic!("node ids 1..=3 are valid")
    };
    [a, b, c]
};

/// What one node was given by the rig, in the order it was given; see [`Rig::tap_node`].
#[derive(Clone, Copy, Debug)]
pub enum NodeInput<'a> {
    /// A frame handed to `Node::on_frame`.
    Frame {
        /// Time, µs.
        now_us: u64,
        /// The frame's identifier.
        id: Id,
        /// Whether it is a remote frame.
        remote: bool,
        /// Its data.
        data: &'a [u8],
    },
    /// A control tick, with the readings handed to `Node::tick`.
    Tick {
        /// Time, µs.
        now_us: u64,
        /// Pressure reading, Pa gauge.
        pressure: Result<f32, SensorFault>,
        /// Length reading, m of contraction.
        length: Result<f32, SensorFault>,
    },
    /// A frame the node sent, as it went to its port.
    Sent {
        /// Time, µs.
        now_us: u64,
        /// The frame's identifier.
        id: Id,
        /// Its data.
        data: &'a [u8],
    },
    /// The valve commands were read (`Node::valve_commands`).
    Valves {
        /// Time, µs.
        now_us: u64,
    },
}

/// Receives a node's inputs as the rig hands them over.
pub type NodeTap = Box<dyn FnMut(NodeInput<'_>) + Send>;

/// Which nodes' valves are driven how.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drive {
    /// Each valve follows its node's PWM output, resolved at every plant step.
    Switched,
    /// The plant weighs the flow by each node's applied duty.
    Averaged,
}

/// Plant, nodes and ports.
pub struct Rig {
    plant: Plant,
    nodes: [Node; 3],
    ports: Vec<Box<dyn Transport>>,
    drive: Drive,
    sync_period_s: f64,
    syncs: u64,
    rejected_frames: u64,
    /// Per port, a SYNC read but not yet handed on (lockstep).
    held_sync: Vec<Option<CanAnyFrame>>,
    /// Per port, its SYNC was already given from node 1's copy.
    sync_already_given: Vec<bool>,
    /// Per node, when its valve commands next change (µs); 0 after anything
    /// that may change them (a tick, a frame), so they are read again.
    valve_edge_us: [u64; 3],
    /// A node whose inputs are reported, and to whom.
    tap: Option<(usize, NodeTap)>,
    /// Per node, its storage file (none: saves last until power-off).
    storage: Option<[FileStorage; 3]>,
    /// With wire timing: the virtual bus whose time follows the plant's.
    wire_clock: Option<VirtualBus>,
    /// Per node, its flash and bootloader: where a program download goes.
    firmware: [NodeFirmware; 3],
    /// The nodes power up without ids ([`Rig::unconfigure_nodes`]).
    unconfigured: bool,
    /// The virtual bus's standard-table bit-rate index.
    bus_bit_rate: u8,
}

/// Whether a frame is the SYNC.
fn is_sync(frame: &CanAnyFrame) -> bool {
    !matches!(frame, CanAnyFrame::Error(_))
        && matches!(frame.id(), Id::Standard(s) if s.as_raw() == MessageKind::Sync.cob_base())
}

/// Whether a frame is an NMT reset node addressed to `node`.
fn is_reset_node(frame: &CanAnyFrame, node: NodeId) -> bool {
    use pamrig_protocol::{Message, NmtCommandSpecifier};
    let nmt = MessageKind::Nmt.cob_base();
    if matches!(frame, CanAnyFrame::Error(_))
        || !matches!(frame.id(), Id::Standard(s) if s.as_raw() == nmt)
    {
        return false;
    }
    matches!(
        Message::decode_parts(frame.id(), frame.is_remote_frame(), frame.data()),
        Ok(Message::Nmt(c)) if c.command == NmtCommandSpecifier::ResetNode && c.target.addresses(node)
    )
}

/// Microseconds of a plant time.
fn micros(t_s: f64) -> u64 {
    (t_s * 1e6).round().max(0.0) as u64
}

impl Rig {
    /// A rig of `file`'s truth plant with three nodes on `ports` (node 1, 2, 3),
    /// for a host that sends SYNC every `sync_period_s`.
    pub fn new(file: &PlantFile, ports: Vec<Box<dyn Transport>>, sync_period_s: f64) -> Self {
        let serials = node_serials(file.seed);
        let mut i = 0;
        let nodes = RIG_NODES.map(|id| {
            let serial = serials.get(i).copied().unwrap_or_default();
            i += 1;
            Node::new(node_config(&file.nominal, id)).with_serial(serial)
        });
        let n_ports = ports.len();
        let drive = match file.truth.integration.valve_mode {
            ValveMode::Pwm => Drive::Switched,
            ValveMode::Averaged => Drive::Averaged,
        };
        Self {
            plant: Plant::new(file),
            nodes,
            ports,
            drive,
            sync_period_s,
            syncs: 0,
            rejected_frames: 0,
            held_sync: vec![None; n_ports],
            valve_edge_us: [0; 3],
            sync_already_given: vec![false; n_ports],
            tap: None,
            storage: None,
            wire_clock: None,
            firmware: RIG_NODES.map(|_| NodeFirmware::factory(dev_public_key())),
            unconfigured: false,
            bus_bit_rate: lss::DEFAULT_BUS_BIT_RATE,
        }
    }

    /// Node `index`'s (0, 1 or 2) flash, bootloader and running image.
    pub fn firmware(&self, index: usize) -> Option<&NodeFirmware> {
        self.firmware.get(index)
    }

    /// Node `index`'s flash and bootloader, to cut its power in a test.
    pub fn firmware_mut(&mut self, index: usize) -> Option<&mut NodeFirmware> {
        self.firmware.get_mut(index)
    }

    /// The public key the nodes' bootloaders check images against (by
    /// default the simulated rig's development key,
    /// [`crate::program_store::dev_public_key`]).
    pub fn set_trusted_key(&mut self, key: [u8; 32]) {
        for fw in &mut self.firmware {
            fw.set_trusted_key(key);
        }
    }

    /// Resets node `index` as its bootloader does: the bootloader runs
    /// (swapping in a marked image, or rolling back one on trial), then the
    /// node's logic starts again and sends its boot-up. With `power_back`
    /// the node's flash has its power again first (after a cut). A node
    /// whose bootloader could not boot stays silent.
    pub fn reset_node(&mut self, index: usize, power_back: bool) {
        if let (Some(fw), Some(node)) = (self.firmware.get_mut(index), self.nodes.get_mut(index)) {
            let _ = fw.reboot(power_back);
            node.reset();
            self.valve_edge_us[index] = 0;
        }
    }

    /// Failures to write the nodes' flash files since the last call.
    pub fn take_storage_errors(&mut self) -> Vec<String> {
        self.firmware
            .iter_mut()
            .filter_map(NodeFirmware::take_storage_error)
            .collect()
    }

    /// Runs the rig on `bus`'s wire timing ([`VirtualBus::set_wire_timing`],
    /// switched on here from `[truth.bus_timing]`, if the plant file has the
    /// section; else nothing changes): the bus time follows the plant's, and
    /// [`Rig::service_timed`] replaces [`Rig::service_lockstep`].
    pub fn with_wire_clock(mut self, file: &PlantFile, bus: &VirtualBus) -> Self {
        if let Some(spec) = &file.truth.bus_timing {
            bus.set_wire_timing(Some(WireTiming {
                bitrate_bps: spec.bit_rate_bps,
                arbitration: spec.arbitration,
            }));
            self.wire_clock = Some(bus.clone());
        }
        self
    }

    /// Whether the rig runs on wire timing ([`Rig::with_wire_clock`]).
    pub fn is_timed(&self) -> bool {
        self.wire_clock.is_some()
    }

    /// Reports every input node `index` (0, 1 or 2) is given from now on
    /// to `tap`: frames, ticks with their readings, reads of its valve
    /// commands, and what it sends. A recording of them replays the node
    /// (`pamrig_node_fw::replay`).
    pub fn tap_node(&mut self, index: usize, tap: NodeTap) {
        self.tap = Some((index, tap));
    }

    fn report(&mut self, index: usize, input: NodeInput<'_>) {
        if let Some((tapped, tap)) = &mut self.tap
            && *tapped == index
        {
            tap(input);
        }
    }

    /// Gives each node its files in `dir` and powers the nodes up from
    /// what they hold: the settings' storage pages (`node1.nvm` …), where
    /// their saves go from now on, and the flash with both image slots and
    /// the bootloader's state (`node1.flash` …), which a program download
    /// and the bootloader change. The bootloaders trust `trusted_key`.
    pub fn with_storage(
        mut self,
        dir: &std::path::Path,
        trusted_key: [u8; 32],
    ) -> Result<Self, FirmwareFileError> {
        self.use_storage(dir, trusted_key)?;
        Ok(self)
    }

    /// [`Rig::with_storage`] on a rig already made (before the host's
    /// first frame: the nodes power up again).
    pub fn use_storage(
        &mut self,
        dir: &std::path::Path,
        trusted_key: [u8; 32],
    ) -> Result<(), FirmwareFileError> {
        for (i, id) in RIG_NODES.iter().enumerate() {
            let path = dir.join(format!("node{id}.flash"));
            self.firmware[i] = NodeFirmware::load(&path, trusted_key)?;
        }
        self.storage = Some(RIG_NODES.map(|id| FileStorage::in_dir(dir, id)));
        for i in 0..self.nodes.len() {
            self.power_up(i);
        }
        Ok(())
    }

    /// Powers the three nodes up again with their configurations changed by
    /// `change` (e.g. the ADC's oversampling); they boot as after a reset.
    /// Meant for before the host's first SYNC: a session already under way
    /// sees its nodes boot again.
    pub fn reconfigure_nodes(&mut self, mut change: impl FnMut(&mut NodeConfig)) {
        for (node, edge) in self.nodes.iter_mut().zip(&mut self.valve_edge_us) {
            let mut config = *node.config();
            change(&mut config);
            *node = Node::new(config).with_serial(lss::serial_of(node));
            *edge = 0;
        }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, for faults switched at run time.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The nodes.
    pub fn nodes(&self) -> &[Node; 3] {
        &self.nodes
    }

    /// SYNCs received so far.
    pub fn syncs(&self) -> u64 {
        self.syncs
    }

    /// Error frames the ports delivered (counted, not handed to the nodes).
    pub fn rejected_frames(&self) -> u64 {
        self.rejected_frames
    }

    /// Advances the plant by `duration_s`, ticking the nodes at their rate
    /// and resolving their valve commands at every plant step where one is
    /// due. Between two such steps the plant advances in one go (with
    /// `"ros2_adaptive"` in as few integration steps as its error allows).
    pub fn advance(&mut self, duration_s: f64) -> Result<(), TransportError> {
        let steps = (duration_s / self.plant.step_s()).round().max(0.0) as u64;
        let mut done = 0;
        while done < steps {
            let now_us = micros(self.plant.time_s());
            if self.nodes.iter().any(|n| n.tick_due(now_us)) {
                let conversions = self.nodes.each_ref().map(|n| n.config().adc_oversampling);
                let readings = self.plant.read_sensors_oversampled(conversions);
                for (i, r) in readings.into_iter().enumerate() {
                    if self.nodes[i].tick_due(now_us) {
                        self.valve_edge_us[i] = 0;
                        let pressure = Ok(r.pressure_pa_gauge as f32);
                        let length = Ok(r.contraction_m as f32);
                        self.report(
                            i,
                            NodeInput::Tick {
                                now_us,
                                pressure,
                                length,
                            },
                        );
                        self.nodes[i].tick(now_us, pressure, length);
                    }
                }
                self.flush()?;
            }
            // The PWM outputs hold between their edges: read them only there.
            for i in 0..self.nodes.len() {
                if now_us < self.valve_edge_us[i] {
                    continue;
                }
                self.report(i, NodeInput::Valves { now_us });
                let node = &mut self.nodes[i];
                let out = node.valve_commands(now_us);
                self.valve_edge_us[i] = node.next_valve_edge_us(now_us);
                let command = match self.drive {
                    Drive::Switched => ValveCommand::Switched {
                        fill: out.fill,
                        exhaust: out.exhaust,
                    },
                    Drive::Averaged => ValveCommand::Duty(f64::from(node.applied_duty())),
                };
                self.plant.command(i, command);
            }
            let quiet = self.steps_without_event(steps - done);
            self.plant.advance_steps(quiet);
            done += quiet;
        }
        Ok(())
    }

    /// How many plant steps (1..=`cap`) pass before the next one at which
    /// a node's tick or valve edge is due.
    fn steps_without_event(&self, cap: u64) -> u64 {
        let mut j = 1;
        while j < cap {
            let now_us = micros(self.plant.time_after_s(j));
            let due = self
                .nodes
                .iter()
                .zip(&self.valve_edge_us)
                .any(|(n, &edge)| n.tick_due(now_us) || now_us >= edge);
            if due {
                break;
            }
            j += 1;
        }
        j
    }

    /// Advances the plant to the first of its steps at or after `t_s`.
    fn advance_to(&mut self, t_s: f64) -> Result<(), TransportError> {
        let step_s = self.plant.step_s();
        let steps = ((t_s - self.plant.time_s()) / step_s - 1e-9).ceil();
        if steps > 0.0 {
            self.advance(steps * step_s)?;
        }
        Ok(())
    }

    /// Handles every frame on the wire in the time it takes (with
    /// [`Rig::with_wire_clock`]; without, as [`Rig::service_lockstep`]).
    /// The plant advances to each frame's arrival (the end of the frame on
    /// the bus, rounded up to a plant step) and the frame is handed to the
    /// nodes there; what they send in answer goes on the bus at that time.
    /// Returns when nothing is on its way: the host has every answer to
    /// what it sent. Returns how many frames were handled.
    pub fn service_timed(&mut self) -> Result<usize, TransportError> {
        let Some(bus) = self.wire_clock.clone() else {
            return self.service_lockstep();
        };
        let mut handled = 0;
        loop {
            let mut arrived = Vec::new();
            for (i, port) in self.ports.iter_mut().enumerate() {
                while let Some(item) = port.try_recv()? {
                    arrived.push((item.t_s, i, item.frame));
                }
            }
            // Stable: frames with the same stamp keep their port's order.
            arrived.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (_, i, frame) in &arrived {
                if is_sync(frame) && *i == 0 {
                    self.syncs += 1;
                }
                self.deliver(*i, frame);
            }
            handled += arrived.len();
            self.flush()?;
            let Some(next_s) = bus.next_arrival_s() else {
                return Ok(handled);
            };
            self.advance_to(next_s)?;
            bus.set_time_s(self.plant.time_s().max(next_s));
        }
    }

    /// Sends what the nodes have queued, each on its own port.
    fn flush(&mut self) -> Result<(), TransportError> {
        if let Some(bus) = &self.wire_clock {
            bus.set_time_s(self.plant.time_s());
        }
        for i in 0..self.nodes.len().min(self.ports.len()) {
            let runs = self.firmware.get(i).is_some_and(NodeFirmware::runs);
            if runs {
                self.flush_lss(i)?;
            }
            // A node whose bootloader could not boot, or on another bit
            // rate than the bus, is not heard.
            let heard = runs && self.on_bus_rate(i);
            while let Some(message) = self.nodes[i].pop_transmit() {
                if !heard {
                    continue;
                }
                if let Ok(encoded) = message.encode::<socketcan::CanFrame>() {
                    let frame = CanAnyFrame::from(encoded.frame);
                    let now_us = micros(self.plant.time_s());
                    self.report(
                        i,
                        NodeInput::Sent {
                            now_us,
                            id: frame.id(),
                            data: frame.data(),
                        },
                    );
                    self.ports[i].send(&frame)?;
                }
            }
            // Program control asked for a reset: its answer is out.
            if self
                .firmware
                .get_mut(i)
                .is_some_and(NodeFirmware::take_reset_request)
            {
                self.reset_node(i, false);
            }
        }
        Ok(())
    }

    /// Hands one received frame to node `i` (error frames are only counted).
    fn deliver(&mut self, i: usize, frame: &CanAnyFrame) {
        if matches!(frame, CanAnyFrame::Error(_)) {
            self.rejected_frames += 1;
            return;
        }
        let now_us = micros(self.plant.time_s());
        self.report(
            i,
            NodeInput::Frame {
                now_us,
                id: frame.id(),
                remote: frame.is_remote_frame(),
                data: frame.data(),
            },
        );
        if !self.on_bus_rate(i) {
            return;
        }
        if let (Some(node), Some(fw)) = (self.nodes.get_mut(i), self.firmware.get_mut(i)) {
            if !fw.runs() {
                return;
            }
            self.valve_edge_us[i] = 0;
            node.on_frame_with_program(
                frame.id(),
                frame.is_remote_frame(),
                frame.data(),
                now_us,
                fw,
            );
            // An NMT reset node restarts the bootloader too.
            if is_reset_node(frame, node.config().node_id) {
                let _ = fw.reboot(false);
            }
            fw.on_nmt_state(node.nmt_state());
            if let Some(st) = self.storage.as_mut().and_then(|s| s.get_mut(i)) {
                node.service_storage(st);
            }
        }
    }

    /// The next frame of port `i`: the one held back earlier, else a new one.
    fn next_frame(&mut self, i: usize) -> Result<Option<CanAnyFrame>, TransportError> {
        if let Some(frame) = self.held_sync.get_mut(i).and_then(Option::take) {
            return Ok(Some(frame));
        }
        match self.ports.get_mut(i) {
            Some(port) => Ok(port.try_recv()?.map(|item| item.frame)),
            None => Ok(None),
        }
    }

    /// Receives and handles every frame waiting on the ports, in lockstep:
    /// each port is read up to its next SYNC, so every node has seen all
    /// frames sent before it (setpoints of the ending cycle included); then
    /// the plant advances one SYNC period and every node gets the SYNC.
    /// Returns how many frames were handled.
    pub fn service_lockstep(&mut self) -> Result<usize, TransportError> {
        let mut handled = 0;
        loop {
            let mut progressed = false;
            for i in 0..self.ports.len() {
                if self.held_sync[i].is_some() {
                    continue;
                }
                while let Some(frame) = self.next_frame(i)? {
                    handled += 1;
                    progressed = true;
                    if is_sync(&frame) {
                        if std::mem::take(&mut self.sync_already_given[i]) {
                            continue;
                        }
                        self.held_sync[i] = Some(frame);
                        break;
                    }
                    self.deliver(i, &frame);
                }
            }
            self.flush()?;
            if let Some(sync) = self.held_sync.first().copied().flatten() {
                if self.syncs > 0 {
                    self.advance(self.sync_period_s)?;
                }
                self.syncs += 1;
                for i in 0..self.ports.len() {
                    // A port whose copy of this SYNC has not arrived yet gets
                    // node 1's copy now and drops its own when it comes.
                    let frame = match self.held_sync[i].take() {
                        Some(own) => own,
                        None => {
                            self.sync_already_given[i] = true;
                            sync
                        }
                    };
                    self.deliver(i, &frame);
                }
                self.flush()?;
                progressed = true;
            }
            if !progressed {
                return Ok(handled);
            }
        }
    }

    /// Waits up to `timeout` for a frame on node 1's port, then handles it
    /// and every other waiting frame in lockstep. Returns how many were handled.
    pub fn wait_lockstep(&mut self, timeout: std::time::Duration) -> Result<usize, TransportError> {
        if self.held_sync.first().is_some_and(Option::is_none) {
            let Some(port) = self.ports.first_mut() else {
                return Ok(0);
            };
            let Some(item) = port.recv_timeout(timeout)? else {
                return Ok(0);
            };
            if is_sync(&item.frame) {
                self.held_sync[0] = Some(item.frame);
            } else {
                // Anything else is handled now; only a SYNC advances the plant.
                self.deliver(0, &item.frame);
                return Ok(1 + self.service_lockstep()?);
            }
        }
        self.service_lockstep()
    }

    /// Handles the frames waiting on the ports without advancing the plant
    /// (real time: [`Rig::advance`] follows the wall clock instead).
    pub fn service_realtime(&mut self) -> Result<usize, TransportError> {
        let mut handled = 0;
        for i in 0..self.ports.len() {
            while let Some(frame) = self.next_frame(i)? {
                if is_sync(&frame) && i == 0 {
                    self.syncs += 1;
                }
                self.deliver(i, &frame);
                handled += 1;
            }
        }
        self.flush()?;
        Ok(handled)
    }

    /// Real time by the receive stamps: every waiting frame is handled at the
    /// plant time of its stamp (`t_s − epoch_s`), the plant first advancing
    /// to it, so frames that waited while this process was not scheduled
    /// still reach the nodes at the times they came (a SYNC is not seen late
    /// by the watchdog). A stamp more than 1 s ahead of the plant (a clock
    /// step) is taken as now. Returns how many frames were handled.
    pub fn service_realtime_stamped(&mut self, epoch_s: f64) -> Result<usize, TransportError> {
        let mut waiting = Vec::new();
        for (i, port) in self.ports.iter_mut().enumerate() {
            while let Some(item) = port.try_recv()? {
                waiting.push((item.t_s - epoch_s, i, item.frame));
            }
        }
        // Stable: frames with the same stamp keep their port's order.
        waiting.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (t_s, i, frame) in &waiting {
            let ahead = t_s - self.plant.time_s();
            if ahead > self.plant.step_s() && ahead < 1.0 {
                self.advance(ahead)?;
            }
            if is_sync(frame) && *i == 0 {
                self.syncs += 1;
            }
            self.deliver(*i, frame);
            self.flush()?;
        }
        Ok(waiting.len())
    }

    /// A one-line summary for logs: time, SYNCs, node states.
    pub fn describe(&self) -> String {
        let states: Vec<String> = self
            .nodes
            .iter()
            .map(|n| match n.node_id() {
                Some(id) => format!("{id}:{}", n.nmt_state().name()),
                None => format!("serial {:08X}:waiting in LSS", lss::serial_of(n)),
            })
            .collect();
        format!(
            "t = {:.3} s, {} SYNC, nodes {}",
            self.plant.time_s(),
            self.syncs,
            states.join(" ")
        )
    }
}
