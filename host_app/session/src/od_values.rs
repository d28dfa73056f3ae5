//! A node's object-dictionary entries as a person types and reads them:
//! found by name (`pressure_loop.k3`) or index (`2000:1`), values in their
//! units, checked as the node checks them before a download.

use pamrig_protocol::od::{self, DataType, Entry, LOAD_SIGNATURE, Number, SAVE_SIGNATURE};
use pamrig_protocol::{AbortCode, NodeId};

/// Why a typed entry cannot be found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EntryError {
    /// Neither a name of the dictionary nor `INDEX[:SUB]` in hex.
    #[error("{0:?} is neither an entry's name nor INDEX[:SUB]")]
    Unreadable(String),
    /// The subindex is not a number.
    #[error("{0:?}: bad subindex")]
    Subindex(String),
    /// No such entry in the dictionary.
    #[error("{index:04X}:{subindex}: {code}")]
    Missing {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// What the node would answer.
        code: AbortCode,
    },
}

/// Finds an entry by name or by `INDEX[:SUB]` (hex index, decimal or `0x` subindex).
pub fn find_entry(spec: &str) -> Result<&'static Entry, EntryError> {
    if let Some(e) = od::by_name(spec) {
        return Ok(e);
    }
    let (index, sub) = spec.split_once(':').unwrap_or((spec, "0"));
    let index = u16::from_str_radix(index.trim_start_matches("0x"), 16)
        .map_err(|_| EntryError::Unreadable(spec.to_owned()))?;
    let subindex = match sub.strip_prefix("0x") {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => sub.parse(),
    }
    .map_err(|_| EntryError::Subindex(spec.to_owned()))?;
    od::find(index, subindex).map_err(|code| EntryError::Missing {
        index,
        subindex,
        code,
    })
}

/// A value read from a node, in words and in JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// The entry.
    pub entry: &'static Entry,
    /// Its raw bytes.
    pub bytes: Vec<u8>,
}

impl Reading {
    fn value_json(&self) -> serde_json::Value {
        match self.entry.number_of(&self.bytes) {
            Some(Number::Real(r)) => serde_json::json!(r),
            Some(Number::Unsigned(u)) => serde_json::json!(u),
            None => serde_json::json!(String::from_utf8_lossy(&self.bytes)),
        }
    }

    /// The value with its unit: `5 1/s`, a string in quotes.
    pub fn value_text(&self) -> String {
        let e = self.entry;
        let value = match e.number_of(&self.bytes) {
            Some(Number::Real(r)) => format!("{r}"),
            Some(Number::Unsigned(u)) => format!("{u}"),
            None => format!("{:?}", String::from_utf8_lossy(&self.bytes)),
        };
        if e.unit.is_empty() {
            value
        } else {
            format!("{value} {}", e.unit)
        }
    }

    /// `2000:1 pressure_loop.k3 = 5 1/s`.
    pub fn text(&self) -> String {
        let e = self.entry;
        format!(
            "{:04X}:{} {} = {}",
            e.index,
            e.subindex,
            e.name,
            self.value_text()
        )
    }

    /// One JSON object.
    pub fn json(&self, node: NodeId) -> serde_json::Value {
        let e = self.entry;
        serde_json::json!({
            "node": node.get(),
            "index": format!("0x{:04X}", e.index),
            "subindex": e.subindex,
            "name": e.name,
            "value": self.value_json(),
            "unit": e.unit,
            "type": e.data_type.name(),
            "access": e.access.eds(),
        })
    }
}

/// The bytes of `value` for `entry`, from a number in the entry's unit
/// (unchecked against its range: the node checks that).
pub fn encode_value(entry: &Entry, value: &str) -> Result<Vec<u8>, ValueError> {
    let not = |what| ValueError::NotANumber {
        text: value.to_owned(),
        what,
    };
    let number = match entry.data_type {
        DataType::Real32 => Number::Real(value.parse::<f32>().map_err(|_| not("a number"))?),
        DataType::VisibleString => return Err(ValueError::ReadOnly { name: entry.name }),
        DataType::Domain => return Err(ValueError::Domain { name: entry.name }),
        _ => Number::Unsigned(
            value
                .parse::<u32>()
                .map_err(|_| not("an unsigned integer"))?,
        ),
    };
    let mut word = [0u8; 4];
    let n = entry.encode(number, &mut word);
    Ok(word.get(..n).unwrap_or_default().to_vec())
}

/// Why a value typed for an entry cannot be written.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValueError {
    /// The entry cannot be written over SDO.
    #[error("{name} is read only")]
    ReadOnly {
        /// The entry's name.
        name: &'static str,
    },
    /// The entry is a DOMAIN: a file's bytes go there by block download,
    /// not a typed value.
    #[error("{name} takes a program image by block download, not a typed value")]
    Domain {
        /// The entry's name.
        name: &'static str,
    },
    /// The text is not a number of the entry's type.
    #[error("{text:?} is not {what}")]
    NotANumber {
        /// What was typed.
        text: String,
        /// What the entry takes ("a number", "an unsigned integer").
        what: &'static str,
    },
    /// The number is outside the entry's range.
    #[error("{value} is {side} the {limit_word} value {limit}{unit}")]
    OutOfRange {
        /// The number typed.
        value: String,
        /// "below" or "above".
        side: &'static str,
        /// "smallest" or "largest".
        limit_word: &'static str,
        /// The limit.
        limit: f64,
        /// The unit with a leading space, or nothing.
        unit: String,
    },
    /// Not a finite number.
    #[error("{0:?} is not a finite number")]
    NotFinite(String),
}

/// The bytes a download of `text` to `entry` sends, checked as the node
/// checks them: the entry writable, the text a number of its type, inside
/// its range. The node would refuse whatever this refuses.
pub fn check_value(entry: &Entry, text: &str) -> Result<Vec<u8>, ValueError> {
    let text = text.trim();
    if entry.data_type == DataType::Domain {
        return Err(ValueError::Domain { name: entry.name });
    }
    if !entry.access.writable() || entry.data_type == DataType::VisibleString {
        return Err(ValueError::ReadOnly { name: entry.name });
    }
    let value = match entry.data_type {
        DataType::Real32 => {
            let v = text.parse::<f32>().map_err(|_| ValueError::NotANumber {
                text: text.to_owned(),
                what: "a number",
            })?;
            if !v.is_finite() {
                return Err(ValueError::NotFinite(text.to_owned()));
            }
            f64::from(v)
        }
        _ => f64::from(text.parse::<u32>().map_err(|_| ValueError::NotANumber {
            text: text.to_owned(),
            what: "an unsigned integer",
        })?),
    };
    let unit = if entry.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", entry.unit)
    };
    let out_of_range = |side, limit_word, limit| ValueError::OutOfRange {
        value: text.to_owned(),
        side,
        limit_word,
        limit,
        unit: unit.clone(),
    };
    if let Some(min) = entry.min.filter(|m| value < *m) {
        return Err(out_of_range("below", "smallest", min));
    }
    if let Some(max) = entry.max.filter(|m| value > *m) {
        return Err(out_of_range("above", "largest", max));
    }
    let bytes = encode_value(entry, text).map_err(|_| ValueError::NotANumber {
        text: text.to_owned(),
        what: "a number",
    })?;
    // What the node checks: the length and, after rounding to the type, the range.
    entry
        .parse(&bytes)
        .map_err(|_| ValueError::NotFinite(text.to_owned()))?;
    Ok(bytes)
}

/// Store the configuration (0x1010) or restore the defaults (0x1011).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Persist {
    /// 0x1010:1 with the "save" signature.
    Save,
    /// 0x1011:1 with the "load" signature.
    Restore,
}

impl Persist {
    /// The entry written (subindex 1) and the signature's bytes.
    pub fn request(self) -> (u16, u8, [u8; 4]) {
        match self {
            Persist::Save => (0x1010, 1, SAVE_SIGNATURE.to_le_bytes()),
            Persist::Restore => (0x1011, 1, LOAD_SIGNATURE.to_le_bytes()),
        }
    }

    /// What the node did, in words, once it took the signature.
    pub fn done_text(self) -> &'static str {
        match self {
            Persist::Save => "stored: a node reset keeps the present configuration",
            Persist::Restore => "the defaults come back at the next node reset",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_refuses_in_words_what_the_node_would_refuse() {
        let k3 = find_entry("pressure_loop.k3").unwrap();
        assert_eq!(check_value(k3, " 7.5 ").unwrap(), 7.5f32.to_le_bytes());
        let why = check_value(k3, "500").unwrap_err().to_string();
        assert_eq!(why, "500 is above the largest value 100 1/s");
        let why = check_value(k3, "0.01").unwrap_err().to_string();
        assert_eq!(why, "0.01 is below the smallest value 0.1 1/s");
        assert!(
            check_value(k3, "abc")
                .unwrap_err()
                .to_string()
                .contains("not a number")
        );
        assert!(check_value(k3, "inf").is_err());
        assert!(check_value(k3, "NaN").is_err());
        let cycles = find_entry("watchdog.cycles").unwrap();
        assert_eq!(check_value(cycles, "20").unwrap(), vec![20]);
        assert!(
            check_value(cycles, "-1")
                .unwrap_err()
                .to_string()
                .contains("unsigned integer")
        );
        assert!(check_value(cycles, "300").is_err());
        assert!(check_value(cycles, "2.5").is_err());
        let live = find_entry("live.pressure").unwrap();
        assert_eq!(
            check_value(live, "1").unwrap_err(),
            ValueError::ReadOnly {
                name: "live.pressure"
            }
        );
        assert!(check_value(find_entry("device_name").unwrap(), "x").is_err());
    }
}
