//! The node-settings window: each node's object dictionary over SDO.
//!
//! "Read all" uploads every entry of [`DICTIONARY`] from the node; each row
//! shows the entry's name, index:subindex, value with its unit, access,
//! range and whether it is control-critical (writable in pre-operational
//! only). A read-write entry has a field for a new value, checked against
//! the entry's type and range as it is typed ([`check_value`]); "Write"
//! downloads the changed values and reads each back, "Save" stores the
//! configuration (0x1010, "save"), "Restore defaults" asks for the defaults
//! at the next reset (0x1011, "load"). Every transfer is a [`SdoJob`] the
//! live loop runs between its cycles; the outcomes come back each frame
//! ([`NodePanel::take_replies`]), so the window never waits for the bus.

use std::collections::BTreeMap;

use egui::{Color32, RichText};
use pamrig_experiment::view::{
    DICTIONARY, Entry, NODES, Number, Persist, Reading, SdoError, check_value,
};

use pamrig_experiment::live::{Command, LiveHandle, SdoJob, SdoReply};

/// Outcomes kept per node, newest first.
const LOG_KEPT: usize = 8;

/// An SDO failure in words: an abort's code in hex and its meaning, a
/// timeout, a node not heard from.
pub fn error_text(e: &SdoError) -> String {
    match e {
        SdoError::Abort { code, .. } => format!(
            "SDO abort 0x{:08X}: {}",
            code.0,
            code.meaning().unwrap_or("unknown abort code")
        ),
        SdoError::Timeout { timeout_ms, .. } => {
            format!("timeout: no SDO response within {timeout_ms} ms")
        }
        other => other.to_string(),
    }
}

/// What a job was sent for.
#[derive(Clone, Copy, Debug)]
enum Purpose {
    /// An upload of entry `DICTIONARY[i]`.
    Read(usize),
    /// The same for the node table's identity columns: not part of a Read all.
    Identity(usize),
    /// A download of entry `DICTIONARY[i]`.
    Write(usize),
    /// 0x1010 or 0x1011.
    Persist(Persist),
}

/// A value as read.
#[derive(Clone, Debug, PartialEq)]
struct Shown {
    /// With its unit.
    text: String,
    /// As a field would hold it.
    plain: String,
}

/// A "Read all" in progress or done.
#[derive(Clone, Copy, Debug, Default)]
struct ReadAll {
    left: usize,
    failed: usize,
    first_queued: Option<u64>,
    last_done: u64,
}

/// One node's page.
#[derive(Debug)]
struct NodePage {
    values: Vec<Option<Result<Shown, String>>>,
    edits: Vec<String>,
    /// The field was typed into since the value came.
    dirty: Vec<bool>,
    read_all: Option<ReadAll>,
    /// The first failure of the Read all in progress, in words.
    first_read_error: Option<String>,
    /// Outcomes of writes, saves, restores and reads, newest first: (ok, text).
    log: Vec<(bool, String)>,
}

impl NodePage {
    fn new() -> Self {
        Self {
            values: vec![None; DICTIONARY.len()],
            edits: vec![String::new(); DICTIONARY.len()],
            dirty: vec![false; DICTIONARY.len()],
            read_all: None,
            first_read_error: None,
            log: Vec::new(),
        }
    }

    fn note(&mut self, ok: bool, text: String) {
        self.log.insert(0, (ok, text));
        self.log.truncate(LOG_KEPT);
    }

    /// Whether field `i` was typed into and holds something else than the value read.
    fn changed(&self, i: usize) -> bool {
        let typed = self.edits.get(i).map_or("", |t| t.trim());
        let read = match self.values.get(i) {
            Some(Some(Ok(v))) => Some(v.plain.as_str()),
            _ => None,
        };
        self.dirty.get(i).copied().unwrap_or(false) && read != Some(typed)
    }

    /// The rows whose field holds a changed value: index and its check.
    fn changes(&self) -> Vec<(usize, Result<Vec<u8>, String>)> {
        DICTIONARY
            .iter()
            .enumerate()
            .filter(|(i, _)| self.changed(*i))
            .map(|(i, e)| {
                let text = self.edits.get(i).map_or("", String::as_str);
                (i, check_value(e, text).map_err(|why| why.to_string()))
            })
            .collect()
    }
}

/// The node-settings window and its pages for nodes 1–3.
#[derive(Debug)]
pub struct NodePanel {
    /// Whether the window is open.
    pub open: bool,
    /// The node shown, 1..=3.
    node: u8,
    pages: [NodePage; 3],
    /// Entries whose name contains this are listed.
    filter: String,
    next_id: u64,
    pending: BTreeMap<u64, (u8, Purpose)>,
    /// The boot-up count of each node whose identity was last asked for.
    identity_asked: [Option<u32>; 3],
}

/// The entries the node table shows beside a node's live values.
pub const IDENTITY: [&str; 4] = [
    "device_name",
    "software_version",
    "identity.serial",
    "error_register",
];

impl Default for NodePanel {
    fn default() -> Self {
        Self::new()
    }
}

fn page_index(node: u8) -> Option<usize> {
    NODES.iter().position(|id| *id == node)
}

fn range_text(e: &Entry) -> String {
    let unit = if e.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", e.unit)
    };
    match (e.min, e.max) {
        (Some(a), Some(b)) => format!("{a} … {b}{unit}"),
        (Some(a), None) => format!("≥ {a}{unit}"),
        (None, Some(b)) => format!("≤ {b}{unit}"),
        (None, None) => "–".to_owned(),
    }
}

impl NodePanel {
    /// A closed window, nothing read yet.
    pub fn new() -> Self {
        Self {
            open: false,
            node: 1,
            pages: [NodePage::new(), NodePage::new(), NodePage::new()],
            filter: String::new(),
            next_id: 1,
            pending: BTreeMap::new(),
            identity_asked: [None; 3],
        }
    }

    /// Reads the [`IDENTITY`] entries of `node`, once per boot-up count
    /// (`boot_ups`): after a reset it may run other firmware.
    pub fn read_identity(&mut self, live: &LiveHandle, node: u8, boot_ups: u32) {
        let Some(p) = page_index(node) else {
            return;
        };
        if self.identity_asked[p] == Some(boot_ups) {
            return;
        }
        self.identity_asked[p] = Some(boot_ups);
        for name in IDENTITY {
            if let Some(e) = DICTIONARY
                .iter()
                .position(|e| e.name == name)
                .and_then(|i| DICTIONARY.get(i).map(|e| (i, e)))
            {
                self.send(
                    live,
                    node,
                    (e.1.index, e.1.subindex),
                    None,
                    Purpose::Identity(e.0),
                );
            }
        }
    }

    /// Transfers sent to `node` whose outcome has not come yet.
    pub fn pending(&self, node: u8) -> usize {
        self.pending.values().filter(|(n, _)| *n == node).count()
    }

    /// The value of entry `name` of `node` as shown, with its unit, once read.
    pub fn value(&self, node: u8, name: &str) -> Option<Result<String, String>> {
        let i = DICTIONARY.iter().position(|e| e.name == name)?;
        let page = self.pages.get(page_index(node)?)?;
        page.values.get(i)?.as_ref().map(|v| match v {
            Ok(s) => Ok(s.text.clone()),
            Err(e) => Err(e.clone()),
        })
    }

    /// The value of entry `name` of `node` as read, without unit or quotes;
    /// `None` until it has been read, or if the read failed.
    pub fn plain(&self, node: u8, name: &str) -> Option<&str> {
        let i = DICTIONARY.iter().position(|e| e.name == name)?;
        let page = self.pages.get(page_index(node)?)?;
        match page.values.get(i)? {
            Some(Ok(shown)) => Some(shown.plain.as_str()),
            _ => None,
        }
    }

    /// The loop cycles the last complete "Read all" of `node` took, from the
    /// first request's arrival in the loop to the last outcome.
    pub fn read_all_cycles(&self, node: u8) -> Option<u64> {
        let r = self.pages.get(page_index(node)?)?.read_all?;
        (r.left == 0).then(|| {
            r.last_done
                .saturating_sub(r.first_queued.unwrap_or(r.last_done))
        })
    }

    fn send(
        &mut self,
        live: &LiveHandle,
        node: u8,
        entry: (u16, u8),
        write: Option<Vec<u8>>,
        purpose: Purpose,
    ) {
        let id = self.next_id;
        self.next_id += 1;
        self.pending.insert(id, (node, purpose));
        live.send(Command::Sdo(SdoJob {
            id,
            node,
            index: entry.0,
            subindex: entry.1,
            write,
        }));
    }

    fn read(&mut self, live: &LiveHandle, node: u8, i: usize) {
        if let Some(e) = DICTIONARY.get(i) {
            self.send(live, node, (e.index, e.subindex), None, Purpose::Read(i));
        }
    }

    fn read_all(&mut self, live: &LiveHandle, node: u8) {
        let Some(p) = page_index(node) else {
            return;
        };
        self.pages[p].first_read_error = None;
        self.pages[p].read_all = Some(ReadAll {
            left: DICTIONARY.len(),
            ..ReadAll::default()
        });
        for i in 0..DICTIONARY.len() {
            self.read(live, node, i);
        }
    }

    fn write(&mut self, live: &LiveHandle, node: u8) {
        let Some(p) = page_index(node) else {
            return;
        };
        for (i, check) in self.pages[p].changes() {
            if let (Ok(bytes), Some(e)) = (check, DICTIONARY.get(i)) {
                self.send(
                    live,
                    node,
                    (e.index, e.subindex),
                    Some(bytes),
                    Purpose::Write(i),
                );
            }
        }
    }

    fn persist(&mut self, live: &LiveHandle, node: u8, what: Persist) {
        let (index, sub, signature) = what.request();
        self.send(
            live,
            node,
            (index, sub),
            Some(signature.to_vec()),
            Purpose::Persist(what),
        );
    }

    /// Takes the loop's SDO outcomes into the pages; a write that went
    /// through is read back.
    pub fn take_replies(&mut self, replies: Vec<SdoReply>, live: &LiveHandle) {
        for reply in replies {
            let Some((node, purpose)) = self.pending.remove(&reply.id) else {
                continue;
            };
            let Some(p) = page_index(node) else {
                continue;
            };
            match purpose {
                Purpose::Read(i) => self.on_read(p, i, &reply, true),
                Purpose::Identity(i) => self.on_read(p, i, &reply, false),
                Purpose::Write(i) => {
                    let name = DICTIONARY.get(i).map_or("?", |e| e.name);
                    let page = &mut self.pages[p];
                    match &reply.result {
                        Ok(_) => {
                            let text = page.edits.get(i).cloned().unwrap_or_default();
                            page.note(true, format!("{name}: wrote {}", text.trim()));
                            if let Some(d) = page.dirty.get_mut(i) {
                                *d = false;
                            }
                            self.read(live, node, i);
                        }
                        Err(e) => {
                            page.note(false, format!("{name}: write refused, {}", error_text(e)))
                        }
                    }
                }
                Purpose::Persist(what) => {
                    let page = &mut self.pages[p];
                    let verb = match what {
                        Persist::Save => "save",
                        Persist::Restore => "restore defaults",
                    };
                    match &reply.result {
                        Ok(_) => page.note(true, format!("node {node}: {}", what.done_text())),
                        Err(e) => page.note(
                            false,
                            format!("node {node}: {verb} failed, {}", error_text(e)),
                        ),
                    }
                }
            }
        }
    }

    /// Shows a value read; `counted`: one of a Read all's.
    fn on_read(&mut self, p: usize, i: usize, reply: &SdoReply, counted: bool) {
        let Some(entry) = DICTIONARY.get(i) else {
            return;
        };
        let page = &mut self.pages[p];
        let value = match &reply.result {
            Ok(bytes) => {
                let reading = Reading {
                    entry,
                    bytes: bytes.clone(),
                };
                let plain = match entry.number_of(bytes) {
                    Some(Number::Real(r)) => format!("{r}"),
                    Some(Number::Unsigned(u)) => format!("{u}"),
                    None => String::from_utf8_lossy(bytes).into_owned(),
                };
                if !page.dirty.get(i).copied().unwrap_or(false)
                    && let Some(edit) = page.edits.get_mut(i)
                {
                    edit.clone_from(&plain);
                }
                Ok(Shown {
                    text: reading.value_text(),
                    plain,
                })
            }
            Err(e) => Err(error_text(e)),
        };
        let failed = value.is_err();
        if let Some(slot) = page.values.get_mut(i) {
            *slot = Some(value);
        }
        match &mut page.read_all {
            Some(r) if counted && r.left > 0 => {
                r.left -= 1;
                r.failed += usize::from(failed);
                r.first_queued = Some(
                    r.first_queued
                        .map_or(reply.queued_at, |q| q.min(reply.queued_at)),
                );
                r.last_done = r.last_done.max(reply.done_at);
                let (done, failed_n) = (r.left == 0, r.failed);
                if let Err(e) = &reply.result
                    && page.first_read_error.is_none()
                {
                    page.first_read_error = Some(format!("{}: {}", entry.name, error_text(e)));
                }
                if done && failed_n > 0 {
                    let first = page.first_read_error.take().unwrap_or_default();
                    page.note(
                        false,
                        format!("Read all: {failed_n} entries not read, the first {first}"),
                    );
                }
            }
            _ => {
                if let Err(e) = &reply.result {
                    page.note(
                        false,
                        format!("{}: read failed, {}", entry.name, error_text(e)),
                    );
                }
            }
        }
    }

    /// The window, if open.
    pub fn ui(&mut self, ctx: &egui::Context, live: &LiveHandle) {
        let mut open = self.open;
        egui::Window::new("Node settings")
            .open(&mut open)
            .default_size([1000.0, 760.0])
            .default_pos([340.0, 60.0])
            .vscroll(false)
            .show(ctx, |ui| self.contents_ui(ui, live));
        self.open = open;
    }

    fn contents_ui(&mut self, ui: &mut egui::Ui, live: &LiveHandle) {
        ui.horizontal(|ui| {
            for id in NODES {
                ui.selectable_value(&mut self.node, id, format!("Node {id}"));
            }
            ui.separator();
            let label = ui.label("filter");
            ui.add(egui::TextEdit::singleline(&mut self.filter).desired_width(140.0))
                .labelled_by(label.id)
                .on_hover_text("List only the entries whose name contains this");
        });
        let node = self.node;
        let Some(p) = page_index(node) else {
            return;
        };
        let busy = self.pending(node);
        let changes = self.pages[p].changes();
        let invalid = changes.iter().any(|(_, c)| c.is_err());
        ui.horizontal(|ui| {
            if ui
                .add_enabled(busy == 0, egui::Button::new("Read all"))
                .on_hover_text("Upload every entry of the dictionary from the node")
                .clicked()
            {
                self.read_all(live, node);
            }
            let can_write = busy == 0 && !changes.is_empty() && !invalid;
            if ui
                .add_enabled(can_write, egui::Button::new("Write"))
                .on_hover_text("Download the changed values, then read them back")
                .on_disabled_hover_text(if invalid {
                    "A value is refused: see its row"
                } else {
                    "No value changed"
                })
                .clicked()
            {
                self.write(live, node);
            }
            if ui
                .add_enabled(busy == 0, egui::Button::new("Save"))
                .on_hover_text(
                    "Store the present configuration (0x1010, \"save\"): a reset keeps it",
                )
                .clicked()
            {
                self.persist(live, node, Persist::Save);
            }
            if ui
                .add_enabled(busy == 0, egui::Button::new("Restore defaults"))
                .on_hover_text(
                    "The default configuration at the next node reset (0x1011, \"load\")",
                )
                .clicked()
            {
                self.persist(live, node, Persist::Restore);
            }
            ui.separator();
            let page = &self.pages[p];
            if busy > 0 {
                ui.label(format!("{busy} transfers to node {node} in progress"));
            } else if let Some(r) = page.read_all {
                let cycles = r
                    .last_done
                    .saturating_sub(r.first_queued.unwrap_or(r.last_done));
                let read = DICTIONARY.len() - r.failed;
                ui.label(format!(
                    "read {read} of {} entries in {cycles} cycles",
                    DICTIONARY.len()
                ));
            }
        });
        let page = &self.pages[p];
        for (ok, text) in page.log.iter().take(3) {
            let color = if *ok {
                Color32::from_rgb(60, 190, 90)
            } else {
                Color32::from_rgb(230, 60, 60)
            };
            ui.label(RichText::new(text).color(color));
        }
        ui.separator();
        let filter = self.filter.trim().to_owned();
        let page = &mut self.pages[p];
        egui::ScrollArea::vertical()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                egui::Grid::new("node_entries")
                    .striped(true)
                    .num_columns(8)
                    .show(ui, |ui| {
                        for h in [
                            "index",
                            "name",
                            "value",
                            "access",
                            "range",
                            "critical",
                            "new value",
                            "",
                        ] {
                            ui.label(RichText::new(h).strong());
                        }
                        ui.end_row();
                        for (i, e) in DICTIONARY.iter().enumerate() {
                            if !filter.is_empty() && !e.name.contains(&filter) {
                                continue;
                            }
                            entry_row_ui(ui, page, i, e);
                            ui.end_row();
                        }
                    });
            });
    }
}

fn entry_row_ui(ui: &mut egui::Ui, page: &mut NodePage, i: usize, e: &Entry) {
    ui.label(RichText::new(format!("{:04X}:{}", e.index, e.subindex)).monospace());
    let name = ui.label(e.name).on_hover_text(e.description);
    match page.values.get(i) {
        Some(Some(Ok(v))) => {
            ui.label(&v.text);
        }
        Some(Some(Err(why))) => {
            ui.label(RichText::new("failed").color(Color32::from_rgb(230, 60, 60)))
                .on_hover_text(why);
        }
        _ => {
            ui.label("–");
        }
    }
    ui.label(e.access.eds());
    ui.label(range_text(e));
    ui.label(if e.critical { "pre-op only" } else { "" })
        .on_hover_text("Control-critical: the node takes a write only in pre-operational");
    if !e.access.writable() {
        ui.label("");
        ui.label("");
        return;
    }
    // Written with their signatures by Save and Restore defaults.
    let persist = match e.index {
        0x1010 => Some("Save"),
        0x1011 => Some("Restore defaults"),
        _ => None,
    };
    if let Some(button) = persist {
        ui.label(RichText::new(format!("({button})")).weak());
        ui.label("");
        return;
    }
    let (Some(text), Some(dirty)) = (page.edits.get_mut(i), page.dirty.get_mut(i)) else {
        return;
    };
    let r = ui
        .add(egui::TextEdit::singleline(text).desired_width(100.0))
        .labelled_by(name.id);
    if r.changed() {
        *dirty = true;
    }
    if !page.changed(i) {
        ui.label("");
        return;
    }
    let text = page.edits.get(i).map_or("", String::as_str);
    match check_value(e, text) {
        Ok(_) => ui.label(RichText::new("to write").color(Color32::from_rgb(90, 150, 230))),
        Err(why) => {
            ui.label(RichText::new(format!("refused: {why}")).color(Color32::from_rgb(230, 60, 60)))
        }
    };
}
