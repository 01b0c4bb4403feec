//! Work items, results and the messages between ranks, with their hand-written byte framing.
//!
//! A frame is `magic "PRZC" | version u8 | kind u8 | reserved u16 | payload length u64 |
//! checksum u64 | payload`, all little-endian. Decoding checks every length and the checksum and
//! returns `Err` on any malformed input; it never panics and never allocates more than the
//! frame's own size.

use crate::framing::{checksum, Reader, Writer};
use std::fmt;

/// One unit of work handed to a rank: a tile of the image or a group of leaves.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WorkItem {
    /// The image rectangle `[x0, x1) x [y0, y1)`.
    Tile {
        /// Unique id of the item within the job.
        id: u32,
        /// Left column (inclusive).
        x0: u32,
        /// Top row (inclusive).
        y0: u32,
        /// Right column (exclusive).
        x1: u32,
        /// Bottom row (exclusive).
        y1: u32,
    },
    /// A group of leaves; `order` is its position in front-to-back visibility order.
    Leaves {
        /// Unique id of the item within the job.
        id: u32,
        /// Visibility rank of the group: smaller is nearer the viewer; unique within the job.
        order: u32,
        /// The leaf indices of the group.
        leaves: Vec<u32>,
    },
}

impl WorkItem {
    /// The item's unique id.
    pub fn id(&self) -> u32 {
        match self {
            WorkItem::Tile { id, .. } | WorkItem::Leaves { id, .. } => *id,
        }
    }
}

/// Work counters reported by a renderer for one item (and summed over items and ranks).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Leaves loaded from the store.
    pub leaves_loaded: u64,
    /// Bytes read from the store.
    pub bytes_read: u64,
    /// Cell faces projected onto the image (the sweep engine).
    pub faces_projected: u64,
    /// Ray-plane crossings found (the traversal engine).
    pub crossings: u64,
    /// Ray segments integrated.
    pub segments: u64,
    /// Gradient evaluations (shading).
    pub gradient_evaluations: u64,
    /// Seconds the renderer reports it was busy.
    pub busy_seconds: f64,
}

impl Counters {
    /// Adds `other` to `self`, field by field.
    pub fn add(&mut self, other: &Counters) {
        self.leaves_loaded += other.leaves_loaded;
        self.bytes_read += other.bytes_read;
        self.faces_projected += other.faces_projected;
        self.crossings += other.crossings;
        self.segments += other.segments;
        self.gradient_evaluations += other.gradient_evaluations;
        self.busy_seconds += other.busy_seconds;
    }
}

/// A rectangle of premultiplied RGBA f32 pixels at (x0, y0) of the image, plus counters.
#[derive(Clone, Debug, PartialEq)]
pub struct ItemResult {
    /// Left column of the rectangle in the image.
    pub x0: u32,
    /// Top row of the rectangle in the image.
    pub y0: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major premultiplied RGBA, `width * height` entries.
    pub rgba: Vec<[f32; 4]>,
    /// What rendering the item cost.
    pub counters: Counters,
}

/// A rectangle of premultiplied RGBA pixels placed at (x0, y0) of the image.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PixelRect {
    /// Left column in the image.
    pub x0: u32,
    /// Top row in the image.
    pub y0: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major premultiplied RGBA, `width * height` entries.
    pub rgba: Vec<[f32; 4]>,
}

/// What one rank did during a job.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RankStats {
    /// The rank these numbers belong to.
    pub rank: u32,
    /// Work items this rank rendered.
    pub items_rendered: u32,
    /// Wall-clock seconds spent inside `WorkRenderer::render`.
    pub render_seconds: f64,
    /// Wall-clock seconds spent compositing.
    pub composite_seconds: f64,
    /// Framed bytes this rank sent (every message except its final statistics).
    pub bytes_sent: u64,
    /// Messages this rank sent (every message except its final statistics).
    pub messages_sent: u64,
    /// Sum of the renderer's counters over this rank's items.
    pub counters: Counters,
}

/// The load balance of a job: the largest render time over the mean of the ranks that rendered
/// (rank 0 counts only when it rendered items); 1 is perfect, and so is a job that rendered
/// nothing.
pub fn load_balance(ranks: &[RankStats]) -> f64 {
    let busy: Vec<f64> = ranks
        .iter()
        .filter(|r| r.rank != 0 || r.items_rendered > 0)
        .map(|r| r.render_seconds)
        .collect();
    let mean = busy.iter().sum::<f64>() / busy.len().max(1) as f64;
    let max = busy.iter().cloned().fold(0.0, f64::max);
    if mean > 0.0 {
        max / mean
    } else {
        1.0
    }
}

/// A message between two ranks.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// Worker to master: give me my next item (dynamic assignment).
    Request,
    /// Master to worker: render this item.
    Assign(WorkItem),
    /// Master to worker: there is no more work.
    NoMoreWork,
    /// Worker to master: the whole result of one item (gather compositing).
    Result {
        /// Id of the rendered item.
        item_id: u32,
        /// Its pixels and counters.
        result: ItemResult,
    },
    /// Any rank to a region owner: the part of one item's result inside the owner's region
    /// (direct-send compositing; may be empty).
    Piece {
        /// Id of the rendered item.
        item_id: u32,
        /// The clipped pixels.
        pixels: PixelRect,
    },
    /// Region owner to master: the finished composite of its region (direct-send).
    Region(PixelRect),
    /// Worker to master: this rank is finished; its statistics.
    Done(RankStats),
    /// Worker to master: this rank failed; the cause.
    Error(String),
    /// Master to workers: the job is over (finished or failed); return now.
    Stop,
    /// Worker to master at the start of a job: I am in this job and can receive its messages.
    Ready,
    /// Master to workers: every rank is ready; start working.
    Go,
    /// Worker to master: a heartbeat, sent when the worker has sent rank 0 nothing else for a
    /// while (it is alive; its current item is still within the stall limit).
    Alive,
}

const MAGIC: [u8; 4] = *b"PRZC";
const VERSION: u8 = 1;
/// Size of the frame header in bytes.
pub const HEADER_BYTES: usize = 24;

impl Message {
    /// The message's kind code, also used as the transport tag.
    pub fn tag(&self) -> u32 {
        match self {
            Message::Request => 1,
            Message::Assign(_) => 2,
            Message::NoMoreWork => 3,
            Message::Result { .. } => 4,
            Message::Piece { .. } => 5,
            Message::Region(_) => 6,
            Message::Done(_) => 7,
            Message::Error(_) => 8,
            Message::Stop => 9,
            Message::Ready => 10,
            Message::Go => 11,
            Message::Alive => 12,
        }
    }

    /// Encodes the message as one frame.
    pub fn encode(&self) -> Vec<u8> {
        let mut payload = Writer::default();
        match self {
            Message::Request
            | Message::NoMoreWork
            | Message::Stop
            | Message::Ready
            | Message::Go
            | Message::Alive => {}
            Message::Assign(item) => payload.item(item),
            Message::Result { item_id, result } => {
                payload.u32(*item_id);
                payload.counters(&result.counters);
                payload.pixels(
                    result.x0,
                    result.y0,
                    result.width,
                    result.height,
                    &result.rgba,
                );
            }
            Message::Piece { item_id, pixels } => {
                payload.u32(*item_id);
                payload.rect(pixels);
            }
            Message::Region(pixels) => payload.rect(pixels),
            Message::Done(stats) => payload.stats(stats),
            Message::Error(cause) => payload.bytes(cause.as_bytes()),
        }
        let payload = payload.0;
        let mut frame = Vec::with_capacity(HEADER_BYTES + payload.len());
        frame.extend_from_slice(&MAGIC);
        frame.push(VERSION);
        frame.push(self.tag() as u8);
        frame.extend_from_slice(&[0, 0]);
        frame.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        frame.extend_from_slice(&checksum(&payload).to_le_bytes());
        frame.extend_from_slice(&payload);
        frame
    }

    /// Decodes one frame received under transport tag `tag`; any inconsistency is an `Err`.
    pub fn decode(tag: u32, frame: &[u8]) -> Result<Message, DecodeError> {
        if frame.len() < HEADER_BYTES {
            return Err(DecodeError(format!(
                "frame of {} bytes is shorter than its header",
                frame.len()
            )));
        }
        if frame[0..4] != MAGIC {
            return Err(DecodeError("bad magic".into()));
        }
        if frame[4] != VERSION {
            return Err(DecodeError(format!(
                "unknown protocol version {}",
                frame[4]
            )));
        }
        let kind = frame[5];
        if frame[6..8] != [0, 0] {
            return Err(DecodeError("reserved header bytes are not zero".into()));
        }
        if u32::from(kind) != tag {
            return Err(DecodeError(format!("kind {kind} does not match tag {tag}")));
        }
        let mut header = Reader(&frame[8..HEADER_BYTES]);
        let length = header.u64()?;
        let expected_sum = header.u64()?;
        let payload = &frame[HEADER_BYTES..];
        if length != payload.len() as u64 {
            return Err(DecodeError(format!(
                "payload length {length} but {} bytes follow the header",
                payload.len()
            )));
        }
        if checksum(payload) != expected_sum {
            return Err(DecodeError("checksum mismatch".into()));
        }
        let mut r = Reader(payload);
        let message = match kind {
            1 => Message::Request,
            2 => Message::Assign(r.item()?),
            3 => Message::NoMoreWork,
            4 => {
                let item_id = r.u32()?;
                let counters = r.counters()?;
                let p = r.rect()?;
                Message::Result {
                    item_id,
                    result: ItemResult {
                        x0: p.x0,
                        y0: p.y0,
                        width: p.width,
                        height: p.height,
                        rgba: p.rgba,
                        counters,
                    },
                }
            }
            5 => Message::Piece {
                item_id: r.u32()?,
                pixels: r.rect()?,
            },
            6 => Message::Region(r.rect()?),
            7 => Message::Done(r.stats()?),
            8 => {
                let raw = r.bytes()?;
                Message::Error(
                    String::from_utf8(raw.to_vec())
                        .map_err(|_| DecodeError("error text is not UTF-8".into()))?,
                )
            }
            9 => Message::Stop,
            10 => Message::Ready,
            11 => Message::Go,
            12 => Message::Alive,
            other => return Err(DecodeError(format!("unknown message kind {other}"))),
        };
        if !r.0.is_empty() {
            return Err(DecodeError(format!(
                "{} trailing bytes after the message",
                r.0.len()
            )));
        }
        Ok(message)
    }
}

/// Why a frame could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeError(pub String);

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "malformed message: {}", self.0)
    }
}

impl std::error::Error for DecodeError {}

#[cfg(test)]
mod tests {
    use super::*;

    fn busy(rank: u32, s: f64) -> RankStats {
        RankStats {
            rank,
            render_seconds: s,
            ..RankStats::default()
        }
    }

    #[test]
    fn load_balance_counts_rank_0_only_when_it_rendered() {
        // Workers busy 1 s and 3 s: mean 2, max 3; a rank 0 that rendered nothing does not count.
        let lb = load_balance(&[busy(0, 0.0), busy(1, 1.0), busy(2, 3.0)]);
        assert!((lb - 1.5).abs() < 1e-12, "{lb}");
        // Rank 0 rendered 2 s: busy 2, 1, 3, mean 2, max 3.
        let mut r0 = busy(0, 2.0);
        r0.items_rendered = 3;
        let lb = load_balance(&[r0, busy(1, 1.0), busy(2, 3.0)]);
        assert!((lb - 1.5).abs() < 1e-12, "{lb}");
        let mut r0 = busy(0, 5.0);
        r0.items_rendered = 1;
        let lb = load_balance(&[r0, busy(1, 1.0)]);
        assert!((lb - 5.0 / 3.0).abs() < 1e-12, "{lb}");
        let mut alone = busy(0, 2.0);
        alone.items_rendered = 4;
        assert_eq!(load_balance(&[alone]), 1.0);
        assert_eq!(load_balance(&[busy(0, 0.0), busy(1, 0.0)]), 1.0);
    }
    use proptest::prelude::*;

    fn samples() -> Vec<Message> {
        let counters = Counters {
            leaves_loaded: 3,
            bytes_read: 1 << 40,
            faces_projected: 7,
            crossings: 8,
            segments: 9,
            gradient_evaluations: 11,
            busy_seconds: 0.25,
        };
        vec![
            Message::Request,
            Message::Assign(WorkItem::Tile {
                id: 4,
                x0: 1,
                y0: 2,
                x1: 30,
                y1: 40,
            }),
            Message::Assign(WorkItem::Leaves {
                id: 5,
                order: 2,
                leaves: vec![9, 8, 7],
            }),
            Message::NoMoreWork,
            Message::Result {
                item_id: 5,
                result: ItemResult {
                    x0: 1,
                    y0: 2,
                    width: 2,
                    height: 1,
                    rgba: vec![[0.5, 0.25, -1.0, 1.0], [f32::MAX, 0.0, 1e-30, 0.125]],
                    counters,
                },
            },
            Message::Piece {
                item_id: 3,
                pixels: PixelRect {
                    x0: 0,
                    y0: 9,
                    width: 0,
                    height: 0,
                    rgba: vec![],
                },
            },
            Message::Region(PixelRect {
                x0: 0,
                y0: 1,
                width: 1,
                height: 1,
                rgba: vec![[0.1, 0.2, 0.3, 0.4]],
            }),
            Message::Done(RankStats {
                rank: 2,
                items_rendered: 3,
                render_seconds: 1.5,
                composite_seconds: 0.5,
                bytes_sent: 99,
                messages_sent: 4,
                counters,
            }),
            Message::Error("leaf 3: truncated brick".into()),
            Message::Stop,
            Message::Ready,
            Message::Go,
            Message::Alive,
        ]
    }

    #[test]
    fn every_message_round_trips() {
        for m in samples() {
            let frame = m.encode();
            assert_eq!(Message::decode(m.tag(), &frame), Ok(m));
        }
    }

    #[test]
    fn truncated_or_extended_frames_are_rejected() {
        for m in samples() {
            let frame = m.encode();
            for cut in 0..frame.len() {
                assert!(
                    Message::decode(m.tag(), &frame[..cut]).is_err(),
                    "{m:?} cut at {cut}"
                );
            }
            let mut longer = frame.clone();
            longer.push(0);
            assert!(Message::decode(m.tag(), &longer).is_err());
        }
    }

    #[test]
    fn wrong_tag_is_rejected() {
        let frame = Message::Stop.encode();
        assert!(Message::decode(Message::Request.tag(), &frame).is_err());
    }

    #[test]
    fn pixel_count_must_match_rectangle() {
        let bad = Message::Region(PixelRect {
            x0: 0,
            y0: 0,
            width: 2,
            height: 2,
            rgba: vec![[0.0; 4]; 3],
        });
        assert!(Message::decode(bad.tag(), &bad.encode()).is_err());
    }

    proptest! {
        #[test]
        fn decoding_arbitrary_bytes_never_panics(tag in 0u32..14, bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = Message::decode(tag, &bytes);
        }

        #[test]
        fn arbitrary_payload_behind_a_valid_header_never_panics(kind in 1u8..13, payload in proptest::collection::vec(any::<u8>(), 0..200)) {
            let mut frame = MAGIC.to_vec();
            frame.extend_from_slice(&[VERSION, kind, 0, 0]);
            frame.extend_from_slice(&(payload.len() as u64).to_le_bytes());
            frame.extend_from_slice(&checksum(&payload).to_le_bytes());
            frame.extend_from_slice(&payload);
            let _ = Message::decode(u32::from(kind), &frame);
        }

        #[test]
        fn flipping_any_bit_is_detected(which in 0usize..13, byte in any::<prop::sample::Index>(), bit in 0u8..8) {
            let m = samples()[which].clone();
            let mut frame = m.encode();
            let i = byte.index(frame.len());
            frame[i] ^= 1 << bit;
            prop_assert!(Message::decode(m.tag(), &frame).is_err());
        }
    }
}
