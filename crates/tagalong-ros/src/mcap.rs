//! A small MCAP writer and reader (format v0, <https://mcap.dev/spec>): records written
//! one after another without chunks, so a recording is readable up to its last complete
//! record even if the process died, and closed with a summary-less footer. Foxglove, the
//! `mcap` CLI and Python's `mcap` read such files (a reader without a summary scans them).
//!
//! Schemas are `ros2msg`, messages `cdr`: the layout rosbag2 writes.

use std::collections::BTreeMap;
use std::io::{self, Read, Write};

/// The file's first and last 8 bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const ATTACHMENT: u8 = 0x09;
    pub const METADATA: u8 = 0x0C;
    pub const DATA_END: u8 = 0x0F;
}

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error("not an MCAP file (bad magic)")]
    Magic,
    #[error("record {opcode:#04x} at byte {offset}: {problem}")]
    Record {
        opcode: u8,
        offset: u64,
        problem: &'static str,
    },
    #[error("message at byte {offset} on unknown channel {channel}")]
    UnknownChannel { offset: u64, channel: u16 },
    #[error(transparent)]
    Io(#[from] io::Error),
}

fn put_str(b: &mut Vec<u8>, s: &str) {
    b.extend_from_slice(&(s.len() as u32).to_le_bytes());
    b.extend_from_slice(s.as_bytes());
}

fn put_map(b: &mut Vec<u8>, m: &[(&str, &str)]) {
    let mut body = Vec::new();
    for (k, v) in m {
        put_str(&mut body, k);
        put_str(&mut body, v);
    }
    b.extend_from_slice(&(body.len() as u32).to_le_bytes());
    b.extend_from_slice(&body);
}

/// Writes records as they come. Channels are registered once per topic.
pub struct McapWriter<W: Write> {
    out: W,
    schemas: BTreeMap<String, u16>,
    channels: BTreeMap<String, (u16, u32)>,
}

impl<W: Write> McapWriter<W> {
    pub fn new(mut out: W, library: &str) -> io::Result<Self> {
        out.write_all(MAGIC)?;
        let mut b = Vec::new();
        put_str(&mut b, "ros2");
        put_str(&mut b, library);
        let mut w = Self {
            out,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
        };
        w.record(op::HEADER, &b)?;
        Ok(w)
    }

    fn record(&mut self, opcode: u8, body: &[u8]) -> io::Result<()> {
        self.out.write_all(&[opcode])?;
        self.out.write_all(&(body.len() as u64).to_le_bytes())?;
        self.out.write_all(body)
    }

    /// The channel of `topic` with a `ros2msg` schema `type_name` (registered on first use).
    pub fn channel(&mut self, topic: &str, type_name: &str, schema: &str) -> io::Result<u16> {
        if let Some((id, _)) = self.channels.get(topic) {
            return Ok(*id);
        }
        let schema_id = match self.schemas.get(type_name) {
            Some(id) => *id,
            None => {
                let id = self.schemas.len() as u16 + 1;
                let mut b = Vec::new();
                b.extend_from_slice(&id.to_le_bytes());
                put_str(&mut b, type_name);
                put_str(&mut b, "ros2msg");
                b.extend_from_slice(&(schema.len() as u32).to_le_bytes());
                b.extend_from_slice(schema.as_bytes());
                self.record(op::SCHEMA, &b)?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let id = self.channels.len() as u16;
        let mut b = Vec::new();
        b.extend_from_slice(&id.to_le_bytes());
        b.extend_from_slice(&schema_id.to_le_bytes());
        put_str(&mut b, topic);
        put_str(&mut b, "cdr");
        put_map(&mut b, &[]);
        self.record(op::CHANNEL, &b)?;
        self.channels.insert(topic.to_string(), (id, 0));
        Ok(id)
    }

    /// One message on `topic` (whose channel exists), times in ns.
    pub fn message(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> io::Result<()> {
        let Some((id, seq)) = self.channels.get_mut(topic) else {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("no channel for {topic}"),
            ));
        };
        *seq = seq.wrapping_add(1);
        let (id, seq) = (*id, *seq);
        let mut b = Vec::with_capacity(22 + data.len());
        b.extend_from_slice(&id.to_le_bytes());
        b.extend_from_slice(&seq.to_le_bytes());
        b.extend_from_slice(&log_time_ns.to_le_bytes());
        b.extend_from_slice(&publish_time_ns.to_le_bytes());
        b.extend_from_slice(data);
        self.record(op::MESSAGE, &b)
    }

    /// A named file inside the recording (the stack's configuration, its map).
    pub fn attachment(
        &mut self,
        name: &str,
        media_type: &str,
        time_ns: u64,
        data: &[u8],
    ) -> io::Result<()> {
        let mut b = Vec::new();
        b.extend_from_slice(&time_ns.to_le_bytes());
        b.extend_from_slice(&time_ns.to_le_bytes());
        put_str(&mut b, name);
        put_str(&mut b, media_type);
        b.extend_from_slice(&(data.len() as u64).to_le_bytes());
        b.extend_from_slice(data);
        b.extend_from_slice(&0u32.to_le_bytes()); // CRC not computed
        self.record(op::ATTACHMENT, &b)
    }

    pub fn metadata(&mut self, name: &str, entries: &[(&str, &str)]) -> io::Result<()> {
        let mut b = Vec::new();
        put_str(&mut b, name);
        put_map(&mut b, entries);
        self.record(op::METADATA, &b)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Data end, a footer without summary, the closing magic.
    pub fn finish(mut self) -> io::Result<W> {
        self.record(op::DATA_END, &0u32.to_le_bytes())?;
        let mut f = Vec::new();
        f.extend_from_slice(&0u64.to_le_bytes());
        f.extend_from_slice(&0u64.to_le_bytes());
        f.extend_from_slice(&0u32.to_le_bytes());
        self.record(op::FOOTER, &f)?;
        self.out.write_all(MAGIC)?;
        self.out.flush()?;
        Ok(self.out)
    }
}

/// One message read back.
#[derive(Debug, Clone, PartialEq)]
pub struct McapMessage {
    pub topic: String,
    /// The channel's schema name (`pkg/msg/Name`).
    pub type_name: String,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
}

/// Everything a recording holds, in file order.
#[derive(Debug, Clone, Default)]
pub struct McapContents {
    pub messages: Vec<McapMessage>,
    /// (name, data) of each attachment.
    pub attachments: Vec<(String, Vec<u8>)>,
    /// (name, entries) of each metadata record.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Whether the footer was found (the recording was closed cleanly).
    pub complete: bool,
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.b.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
    fn map(&mut self) -> Option<BTreeMap<String, String>> {
        let n = self.u32()? as usize;
        let mut inner = Cursor {
            b: self.take(n)?,
            at: 0,
        };
        let mut m = BTreeMap::new();
        while inner.at < inner.b.len() {
            let k = inner.string()?;
            let v = inner.string()?;
            m.insert(k, v);
        }
        Some(m)
    }
    fn rest(&mut self) -> &'a [u8] {
        let s = &self.b[self.at.min(self.b.len())..];
        self.at = self.b.len();
        s
    }
}

/// Read a whole (unchunked or chunkless) recording. A truncated last record ends the
/// messages (`complete` false); a malformed record in the middle is an error.
pub fn read_mcap(mut input: impl Read) -> Result<McapContents, McapError> {
    let mut bytes = Vec::new();
    input.read_to_end(&mut bytes)?;
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(McapError::Magic);
    }
    let mut out = McapContents::default();
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut c = Cursor { b: &bytes, at: 8 };
    loop {
        let offset = c.at as u64;
        let Some(opcode) = c.take(1).map(|b| b[0]) else {
            break;
        };
        let Some(len) = c.u64() else { break };
        let Some(body) = usize::try_from(len).ok().and_then(|n| c.take(n)) else {
            break; // a record cut off by a crash: the recording ends before it
        };
        let bad = |problem| McapError::Record {
            opcode,
            offset,
            problem,
        };
        let mut r = Cursor { b: body, at: 0 };
        match opcode {
            op::SCHEMA => {
                let id = r.u16().ok_or_else(|| bad("short schema"))?;
                let name = r.string().ok_or_else(|| bad("schema name"))?;
                schemas.insert(id, name);
            }
            op::CHANNEL => {
                let id = r.u16().ok_or_else(|| bad("short channel"))?;
                let schema = r.u16().ok_or_else(|| bad("short channel"))?;
                let topic = r.string().ok_or_else(|| bad("channel topic"))?;
                let type_name = schemas.get(&schema).cloned().unwrap_or_default();
                channels.insert(id, (topic, type_name));
            }
            op::MESSAGE => {
                let channel = r.u16().ok_or_else(|| bad("short message"))?;
                let sequence = r.u32().ok_or_else(|| bad("short message"))?;
                let log_time_ns = r.u64().ok_or_else(|| bad("short message"))?;
                let publish_time_ns = r.u64().ok_or_else(|| bad("short message"))?;
                let (topic, type_name) = channels
                    .get(&channel)
                    .cloned()
                    .ok_or(McapError::UnknownChannel { offset, channel })?;
                out.messages.push(McapMessage {
                    topic,
                    type_name,
                    sequence,
                    log_time_ns,
                    publish_time_ns,
                    data: r.rest().to_vec(),
                });
            }
            op::ATTACHMENT => {
                r.u64().ok_or_else(|| bad("short attachment"))?;
                r.u64().ok_or_else(|| bad("short attachment"))?;
                let name = r.string().ok_or_else(|| bad("attachment name"))?;
                r.string().ok_or_else(|| bad("attachment media type"))?;
                let n = r.u64().ok_or_else(|| bad("short attachment"))?;
                let data = usize::try_from(n)
                    .ok()
                    .and_then(|n| r.take(n))
                    .ok_or_else(|| bad("attachment data"))?;
                out.attachments.push((name, data.to_vec()));
            }
            op::METADATA => {
                let name = r.string().ok_or_else(|| bad("metadata name"))?;
                let m = r.map().ok_or_else(|| bad("metadata map"))?;
                out.metadata.push((name, m));
            }
            op::FOOTER => {
                out.complete = true;
                break;
            }
            _ => {} // header, data end, chunks/indexes of other writers: skipped
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        let mut w = McapWriter::new(Vec::new(), "test").unwrap();
        w.channel("/a", "std_msgs/msg/String", "string data\n")
            .unwrap();
        w.channel("/b", "std_msgs/msg/String", "string data\n")
            .unwrap();
        w.attachment("cfg.json", "application/json", 5, b"{}")
            .unwrap();
        w.metadata("tagalong", &[("k", "v")]).unwrap();
        w.message("/a", 10, 9, &[1, 2, 3]).unwrap();
        w.message("/b", 11, 11, &[4]).unwrap();
        w.message("/a", 12, 12, &[]).unwrap();
        assert!(w.message("/c", 0, 0, &[]).is_err());
        w.finish().unwrap()
    }

    #[test]
    fn what_is_written_reads_back_in_order() {
        let bytes = sample();
        assert_eq!(&bytes[bytes.len() - 8..], MAGIC);
        let c = read_mcap(bytes.as_slice()).unwrap();
        assert!(c.complete);
        let topics: Vec<_> = c.messages.iter().map(|m| m.topic.as_str()).collect();
        assert_eq!(topics, ["/a", "/b", "/a"]);
        assert_eq!(c.messages[0].data, [1, 2, 3]);
        assert_eq!(c.messages[2].sequence, 2);
        assert_eq!(c.messages[1].type_name, "std_msgs/msg/String");
        assert_eq!(c.attachments, [("cfg.json".to_string(), b"{}".to_vec())]);
        assert_eq!(c.metadata[0].1["k"], "v");
    }

    #[test]
    fn a_recording_cut_short_reads_up_to_its_last_whole_record() {
        let bytes = sample();
        // After the second message: the third (9 + 22 bytes), data end (9 + 4), footer
        // (9 + 20), magic (8). Cut 10 bytes into the third message.
        let tail = 31 + 13 + 29 + 8;
        let cut = &bytes[..bytes.len() - tail + 10];
        let c = read_mcap(cut).unwrap();
        assert!(!c.complete);
        assert_eq!(c.messages.len(), 2);
        assert!(matches!(read_mcap(&b"nope"[..]), Err(McapError::Magic)));
    }
}
