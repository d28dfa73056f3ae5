//! `pamrig decode`: candump text in, one decoded message per line out.

use std::io::{BufRead, Write};

use pamrig_protocol::embedded_can::Id;
use pamrig_protocol::lss::{self, LssError, LssRequest, LssResponse};
use pamrig_protocol::{
    ErrorCode, Message, NmtCommandSpecifier, NmtState, SetpointMode, SignalValue, SignalValues,
};
use serde_json::{Map, Value, json};

use crate::candump::{self, DumpRecord, Line, LineReader};

/// Output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// One readable line per message.
    Text,
    /// One JSON object per line.
    Json,
}

/// Counts of one decode run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    /// Lines that decoded to a protocol message.
    pub decoded: u64,
    /// Lines that did not.
    pub errors: u64,
}

/// A decoded line: the record and what its frame holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    /// What candump printed.
    pub record: DumpRecord,
    /// The frame's content.
    pub content: Content,
}

/// What a frame on the bus holds.
#[derive(Clone, Debug, PartialEq)]
pub enum Content {
    /// A message of the protocol.
    Message(Message),
    /// An LSS frame (CiA 305, identifiers 0x7E5 and 0x7E4), read by the
    /// DBC's signals whatever its command specifier.
    Lss {
        /// The master's request (0x7E5), else a slave's answer (0x7E4).
        master: bool,
        /// Its 8 bytes.
        data: [u8; 8],
    },
}

impl Content {
    /// The DBC's name of the message.
    pub fn dbc_name(&self) -> String {
        match self {
            Content::Message(m) => m.dbc_name().to_string(),
            Content::Lss { master: true, .. } => lss::LSS_MASTER_NAME.to_owned(),
            Content::Lss { master: false, .. } => lss::LSS_SLAVE_NAME.to_owned(),
        }
    }

    /// The node a per-node message is of or for.
    pub fn node(&self) -> Option<u8> {
        match self {
            Content::Message(m) => m.node().map(|n| n.get()),
            Content::Lss { .. } => None,
        }
    }

    /// The DBC's signals with their values on the wire.
    pub fn signal_values(&self) -> SignalValues {
        match self {
            Content::Message(m) => m.signal_values(),
            Content::Lss { data, .. } => lss::signal_values(data)
                .map(|v| v.into_iter().collect())
                .unwrap_or_default(),
        }
    }

    /// An LSS frame's request or answer in words (`None` for other messages).
    fn lss_meaning(&self) -> Option<String> {
        match self {
            Content::Message(_) => None,
            Content::Lss { master: true, data } => Some(match LssRequest::decode(data) {
                Ok(r) => format!("{r:?}"),
                Err(e) => format!("not a request: {e}"),
            }),
            Content::Lss {
                master: false,
                data,
            } => Some(match LssResponse::decode(data) {
                Ok(r) => format!("{r:?}"),
                Err(e) => format!("not an answer: {e}"),
            }),
        }
    }
}

/// The LSS content of a frame on 0x7E5 or 0x7E4; `None` for other identifiers.
fn lss_content(id: Id, remote: bool, data: &[u8]) -> Option<Result<Content, String>> {
    let Id::Standard(raw) = id else {
        return None;
    };
    let master = match raw.as_raw() {
        lss::LSS_MASTER_ID => true,
        lss::LSS_SLAVE_ID => false,
        _ => return None,
    };
    if remote {
        return Some(Err("an LSS frame is never a remote frame".to_owned()));
    }
    Some(match data.first_chunk::<8>().filter(|_| data.len() == 8) {
        Some(bytes) => Ok(Content::Lss {
            master,
            data: *bytes,
        }),
        None => Err(LssError::Length(data.len()).to_string()),
    })
}

/// Decodes one line of candump text.
pub fn decode_line(line: &str) -> Result<Decoded, String> {
    let record = candump::parse_line(line).map_err(|e| e.to_string())?;
    let frame = &record.frame;
    if frame.error {
        return Err(format!("CAN error frame (class 0x{:08X})", frame.raw_id()));
    }
    let content = match lss_content(frame.id, frame.remote, &frame.data) {
        Some(lss) => lss?,
        None => Message::decode_parts(frame.id, frame.remote, &frame.data)
            .map(Content::Message)
            .map_err(|e| e.to_string())?,
    };
    Ok(Decoded { record, content })
}

/// A signal's value as JSON: an integer for unit-scaled signals, else a float.
fn json_value(v: &SignalValue) -> Value {
    if v.signal.scale == 1.0 && v.signal.offset == 0.0 {
        json!(v.raw)
    } else {
        json!(v.value())
    }
}

/// The JSON object of a decoded line; field names are the DBC's signal names.
pub fn to_json(d: &Decoded) -> Value {
    let fields: Map<String, Value> = d
        .content
        .signal_values()
        .iter()
        .map(|v| (v.signal.name.to_string(), json_value(v)))
        .collect();
    json!({
        "t": d.record.t_s,
        "iface": d.record.iface,
        "id": d.record.frame.raw_id(),
        "msg": d.content.dbc_name(),
        "node": d.content.node(),
        "fields": fields,
    })
}

/// Name of an enumerated value, for the text form.
fn value_name(v: &SignalValue) -> Option<&'static str> {
    let raw = u8::try_from(v.raw).ok();
    match v.signal.name {
        "command" => raw
            .and_then(NmtCommandSpecifier::from_raw)
            .map(|c| match c {
                NmtCommandSpecifier::Start => "start",
                NmtCommandSpecifier::Stop => "stop",
                NmtCommandSpecifier::EnterPreOperational => "enter pre-operational",
                NmtCommandSpecifier::ResetNode => "reset node",
                NmtCommandSpecifier::ResetCommunication => "reset communication",
            }),
        "nmt_state" => raw.and_then(NmtState::from_raw).map(NmtState::name),
        "mode" => raw.and_then(SetpointMode::from_raw).map(|m| match m {
            SetpointMode::Hold => "hold",
            SetpointMode::Control => "control",
            SetpointMode::Vent => "vent",
        }),
        "error_code" => u16::try_from(v.raw).ok().map(|c| ErrorCode(c).describe()),
        _ => None,
    }
}

/// Decimal places that show one resolution step of `scale`.
fn decimals(scale: f64) -> usize {
    let mut step = scale.abs();
    let mut places = 0;
    while step < 1.0 - 1e-9 && places < 12 {
        step *= 10.0;
        places += 1;
    }
    places
}

/// The readable line of a decoded message.
pub fn to_text(d: &Decoded) -> String {
    let mut out = String::new();
    if let Some(t) = d.record.t_s {
        out.push_str(&format!("({t:.6}) "));
    }
    out.push_str(&format!(
        "{} {:03X} {}",
        d.record.iface,
        d.record.frame.raw_id(),
        d.content.dbc_name()
    ));
    for v in d.content.signal_values() {
        let unit = if v.signal.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", v.signal.unit)
        };
        let value = if v.signal.name == "error_code" {
            format!("0x{:04X}", v.raw)
        } else if v.signal.scale == 1.0 && v.signal.offset == 0.0 {
            v.raw.to_string()
        } else {
            format!("{:.*}", decimals(v.signal.scale), v.value())
        };
        out.push_str(&format!(" {}={value}{unit}", v.signal.name));
        if let Some(name) = value_name(&v) {
            out.push_str(&format!(" ({name})"));
        }
    }
    if let Some(meaning) = d.content.lss_meaning() {
        out.push_str(&format!(" ({meaning})"));
    }
    out
}

/// The JSON object of a line that did not decode.
pub fn error_json(error: &str, line: &str) -> Value {
    json!({ "error": error, "line": line })
}

/// Decodes every line of `input` onto `output`; a bad line is reported in
/// place and decoding goes on. Returns the counts, or the first write error.
pub fn run(
    input: impl BufRead,
    mut output: impl Write,
    format: Format,
) -> std::io::Result<Summary> {
    let mut lines = LineReader::new(input);
    let mut summary = Summary::default();
    while let Some(line) = lines.next_line()? {
        let (text, result) = match line {
            Line::Text(text) => {
                if text.trim().is_empty() {
                    continue;
                }
                let result = decode_line(&text);
                (text, result)
            }
            Line::NotUtf8(text) => (text, Err("line is not valid UTF-8".to_string())),
            Line::TooLong(start) => (
                start,
                Err(format!(
                    "line longer than {} bytes",
                    candump::MAX_LINE_BYTES
                )),
            ),
        };
        match (&result, format) {
            (Ok(d), Format::Json) => writeln!(output, "{}", to_json(d))?,
            (Ok(d), Format::Text) => writeln!(output, "{}", to_text(d))?,
            (Err(e), Format::Json) => writeln!(output, "{}", error_json(e, &text))?,
            (Err(e), Format::Text) => writeln!(output, "error: {e}: {text}")?,
        }
        match result {
            Ok(_) => summary.decoded += 1,
            Err(_) => summary.errors += 1,
        }
    }
    output.flush()?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode_all(input: &[u8], format: Format) -> (String, Summary) {
        let mut out = Vec::new();
        let summary = run(input, &mut out, format).unwrap();
        (String::from_utf8(out).unwrap(), summary)
    }

    /// The JSON lines of `input`, one value each, and the counts.
    fn decode_json(input: &[u8]) -> (Vec<Value>, Summary) {
        let (out, summary) = decode_all(input, Format::Json);
        let lines = out
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (lines, summary)
    }

    #[test]
    fn json_lines_carry_dbc_names_and_physical_values() {
        let (out, summary) = decode_all(
            b"(1700000000.123456) vcan0 181#60EAD43010270701\n",
            Format::Json,
        );
        assert_eq!(
            summary,
            Summary {
                decoded: 1,
                errors: 0
            }
        );
        let v: Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(v["msg"], "SAMPLE_1");
        assert_eq!(v["node"], 1);
        assert_eq!(v["id"], 0x181);
        assert_eq!(v["iface"], "vcan0");
        let f = &v["fields"];
        assert!((f["contraction"].as_f64().unwrap() - 0.3).abs() < 1e-12);
        assert!((f["pressure"].as_f64().unwrap() - 250_000.0).abs() < 1e-9);
        assert!((f["duty_cmd"].as_f64().unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(f["sync_counter"], 7);
        assert_eq!(f["flag_watchdog"], 1);
        assert_eq!(f["flag_overpressure"], 0);
    }

    #[test]
    fn a_bad_line_is_reported_and_decoding_goes_on() {
        let input = b"garbage\n  vcan0  191   [8]  00 00 00 00 00 00 00 00\n\xff\xff\n  vcan0  080   [1]  05\n";
        let (lines, summary) = decode_json(input);
        assert_eq!(
            summary,
            Summary {
                decoded: 1,
                errors: 3
            }
        );
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0]["line"], "garbage");
        assert!(
            lines[1]["error"]
                .as_str()
                .unwrap()
                .contains("unknown identifier")
        );
        assert!(lines[2]["error"].as_str().unwrap().contains("UTF-8"));
        assert_eq!(lines[3]["msg"], "SYNC");
        assert_eq!(lines[3]["t"], Value::Null);
    }

    #[test]
    fn text_lines_name_units_and_enumerations() {
        let (out, _) = decode_all(
            b"  can0  201   [8]  A8 61 00 00 00 00 03 01\n",
            Format::Text,
        );
        assert!(out.contains("SETPOINT_1"), "{out}");
        assert!(
            out.contains("p_d=250000 Pa") || out.contains("p_d=250000.0 Pa"),
            "{out}"
        );
        assert!(out.contains("mode=1 (control)"), "{out}");
        let (out, _) = decode_all(
            b"  can0  083   [8]  10 FF 80 00 00 00 00 00\n",
            Format::Text,
        );
        assert!(out.contains("error_code=0xFF10 (overpressure"), "{out}");
    }

    #[test]
    fn lss_frames_are_named_read_by_their_signals_and_told_in_words() {
        // A fastscan's start, the answer of a slave, a request with a command
        // no master sends, and two frames LSS never has.
        let input = b"(1.000000) vcan0 7E5#5100000000800000\n\
            (1.000100) vcan0 7E4#4F00000000000000\n\
            (1.000200) vcan0 7E5#FF00000000000000\n\
            (1.000300) vcan0 7E5#5100\n\
            (1.000400) vcan0 7E4#R\n";
        let (lines, summary) = decode_json(input);
        assert_eq!(
            summary,
            Summary {
                decoded: 3,
                errors: 2
            }
        );
        assert_eq!(lines[0]["msg"], "LSS_MASTER");
        assert_eq!(lines[0]["node"], Value::Null);
        assert_eq!(lines[0]["fields"]["cs"], 0x51);
        assert_eq!(lines[0]["fields"]["bit_checked"], 0x80);
        assert_eq!(lines[1]["msg"], "LSS_SLAVE");
        assert_eq!(lines[1]["fields"]["cs"], 0x4F);
        assert_eq!(lines[2]["fields"]["cs"], 0xFF);
        assert!(
            lines[3]["error"].as_str().unwrap().contains("8 bytes"),
            "{}",
            lines[3]
        );
        assert!(
            lines[4]["error"].as_str().unwrap().contains("remote"),
            "{}",
            lines[4]
        );
        let (out, _) = decode_all(input, Format::Text);
        let text: Vec<&str> = out.lines().collect();
        assert!(
            text[0].contains("LSS_MASTER cs=81 value=0 bit_checked=128"),
            "{}",
            text[0]
        );
        assert!(text[0].contains("(FastScan {"), "{}", text[0]);
        assert!(text[1].contains("(IdentifySlave)"), "{}", text[1]);
        assert!(text[2].contains("(not a request:"), "{}", text[2]);
    }
}
