//! Work items, results and the messages between ranks, and their wire format: serde types in
//! postcard's compact binary encoding inside the checked frame of framing.rs (magic, protocol
//! version, kind, length, xxh3 checksum).
//!
//! Decoding checks the frame, then decodes the payload and checks what the types cannot say
//! (a rectangle's pixel count, nothing left over); any malformed input is an `Err`, never a
//! panic, and a hostile length allocates at most postcard's cautious bound, not the length.

use crate::framing::{open_frame, seal, unframe};
use serde::{Deserialize, Serialize};

/// One unit of work handed to a rank: a tile of the image or a group of leaves.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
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
    /// The longest per-pixel intersection list seen (the sweep engine; a maximum, not a sum).
    pub longest_list: u64,
    /// Leaf visits skipped because every pixel under the leaf was already opaque.
    pub leaves_skipped_opaque: u64,
    /// Leaf visits skipped in a `mip` / `minip` render because no pixel could change.
    pub leaves_skipped_mode: u64,
    /// Seconds the renderer reports it was busy.
    pub busy_seconds: f64,
}

impl Counters {
    /// The counters of one rendered item: the render driver's `stats`, the leaves and bytes
    /// the item read from its source, and the seconds it took.
    pub fn of_render(
        stats: &przsweep_sweep::RenderStats,
        leaves_loaded: u64,
        bytes_read: u64,
        busy_seconds: f64,
    ) -> Counters {
        Counters {
            leaves_loaded,
            bytes_read,
            faces_projected: stats.faces_projected,
            crossings: stats.crossings,
            segments: stats.segments,
            gradient_evaluations: stats.gradient_evaluations,
            longest_list: stats.longest_list,
            leaves_skipped_opaque: stats.leaves_skipped_opaque,
            leaves_skipped_mode: stats.leaves_skipped_mode,
            busy_seconds,
        }
    }

    /// Adds `other` to `self`, field by field (the longest list is the larger of the two).
    pub fn add(&mut self, other: &Counters) {
        self.leaves_loaded += other.leaves_loaded;
        self.bytes_read += other.bytes_read;
        self.faces_projected += other.faces_projected;
        self.crossings += other.crossings;
        self.segments += other.segments;
        self.gradient_evaluations += other.gradient_evaluations;
        self.longest_list = self.longest_list.max(other.longest_list);
        self.leaves_skipped_opaque += other.leaves_skipped_opaque;
        self.leaves_skipped_mode += other.leaves_skipped_mode;
        self.busy_seconds += other.busy_seconds;
    }
}

/// A rectangle of premultiplied RGBA f32 pixels at (x0, y0) of the image, plus counters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    #[serde(with = "crate::pixel_bytes")]
    pub rgba: Vec<[f32; 4]>,
    /// What rendering the item cost.
    pub counters: Counters,
}

/// A rectangle of premultiplied RGBA pixels placed at (x0, y0) of the image.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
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
    #[serde(with = "crate::pixel_bytes")]
    pub rgba: Vec<[f32; 4]>,
}

/// What one rank did during a job.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Worker to master: give me my next item (dynamic assignment); `finished` names the
    /// items this worker finished since its last message whose pixels wait in its open run
    /// (run.rs), so that the dealer knows they are done before their result comes.
    Request {
        /// Items finished into the open run.
        finished: Vec<u32>,
    },
    /// Master to worker: render this item.
    Assign(WorkItem),
    /// Master to worker: there is no more work.
    NoMoreWork,
    /// Worker to master: the whole result of one item, or of a run of consecutive leaf
    /// groups (gather compositing).
    Result {
        /// Ids of the rendered items, front to back.
        item_ids: Vec<u32>,
        /// Its pixels and counters.
        result: ItemResult,
    },
    /// Any rank to a region owner: the part of one item's (or run's) result inside the
    /// owner's region (direct-send compositing; may be empty).
    Piece {
        /// Ids of the rendered items, front to back.
        item_ids: Vec<u32>,
        /// The clipped pixels.
        pixels: PixelRect,
    },
    /// Region owner to master: the finished composite of its region (direct-send).
    Region(PixelRect),
    /// Worker to master: this rank is finished; its statistics.
    Done(RankStats),
    /// Any rank to the master: this rank failed; the cause.
    Error {
        /// The work item to blame, if one is.
        item: Option<u32>,
        /// What went wrong.
        message: String,
    },
    /// Master to workers: the job is over (finished or failed); return now.
    Stop,
    /// Worker to master at the start of a job: I am in this job and can receive its messages.
    Ready,
    /// Master to workers: every rank is ready; start working.
    Go,
    /// Worker to master: rank `rank` is lost (a message to it was not received in time).
    Lost {
        /// The lost rank.
        rank: u32,
        /// How it was found lost, and by whom.
        message: String,
    },
    /// Worker to master: a heartbeat, sent when the worker has sent rank 0 nothing else for a
    /// while (it is alive; its current item is still within the stall limit).
    Alive,
}

impl Message {
    /// The kind code (and transport tag) of [`Message::Result`].
    pub(crate) const RESULT_TAG: u32 = 4;

    /// The message's kind code, also used as the transport tag.
    pub fn tag(&self) -> u32 {
        match self {
            Message::Request { .. } => 1,
            Message::Assign(_) => 2,
            Message::NoMoreWork => 3,
            Message::Result { .. } => Message::RESULT_TAG,
            Message::Piece { .. } => 5,
            Message::Region(_) => 6,
            Message::Done(_) => 7,
            Message::Error { .. } => 8,
            Message::Stop => 9,
            Message::Ready => 10,
            Message::Go => 11,
            Message::Alive => 12,
            Message::Lost { .. } => 13,
        }
    }

    /// Encodes the message as one frame.
    pub fn encode(&self) -> Vec<u8> {
        let mut frame = open_frame(self.tag() as u8, self.payload_hint());
        frame = match postcard::to_extend(self, frame) {
            Ok(frame) => frame,
            // postcard fails only on types it cannot represent (sequences of unknown length,
            // u128 in some modes); these plain structs and vectors are not among them.
            Err(e) => unreachable!("postcard cannot encode a message: {e}"),
        };
        seal(&mut frame);
        frame
    }

    /// About how many payload bytes the message takes (for the frame's first allocation).
    fn payload_hint(&self) -> usize {
        match self {
            Message::Result { result, .. } => 96 + result.rgba.len() * 16,
            Message::Piece { pixels, .. } | Message::Region(pixels) => 32 + pixels.rgba.len() * 16,
            Message::Assign(WorkItem::Leaves { leaves, .. }) => 16 + leaves.len() * 5,
            Message::Error { message, .. } | Message::Lost { message, .. } => 16 + message.len(),
            _ => 128,
        }
    }

    /// Decodes one frame received under transport tag `tag`; any inconsistency is an `Err`.
    pub fn decode(tag: u32, frame: &[u8]) -> Result<Message, DecodeError> {
        let (kind, payload) = unframe(tag, frame)?;
        let (message, rest): (Message, _) =
            postcard::take_from_bytes(payload).map_err(|e| DecodeError::Payload {
                kind,
                detail: e.to_string(),
            })?;
        if !rest.is_empty() {
            return Err(DecodeError::TrailingBytes { count: rest.len() });
        }
        if message.tag() != u32::from(kind) {
            return Err(DecodeError::KindInFrame {
                message: message.tag(),
                frame: kind,
            });
        }
        let rect = match &message {
            Message::Result { result: r, .. } => Some((r.width, r.height, r.rgba.len())),
            Message::Piece { pixels: p, .. } | Message::Region(p) => {
                Some((p.width, p.height, p.rgba.len()))
            }
            _ => None,
        };
        if let Some((width, height, n)) = rect {
            if u64::from(width) * u64::from(height) != n as u64 {
                return Err(DecodeError::PixelCount {
                    width,
                    height,
                    pixels: n,
                });
            }
        }
        Ok(message)
    }
}

/// Why a frame could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The frame is shorter than its header.
    #[error(
        "malformed message: frame of {len} bytes is shorter than its {}-byte header",
        crate::framing::HEADER_BYTES
    )]
    Short {
        /// The frame's length in bytes.
        len: usize,
    },
    /// The header does not start with the protocol's magic.
    #[error("malformed message: bad magic")]
    BadMagic,
    /// The sender speaks another protocol version.
    #[error(
        "malformed message: protocol version {got} from the sender, but this build speaks \
         version {}: every rank must run the same przsweep",
        crate::framing::PROTOCOL_VERSION
    )]
    Version {
        /// The sender's version.
        got: u8,
    },
    /// The header's reserved bytes are not zero.
    #[error("malformed message: reserved header bytes are not zero")]
    Reserved,
    /// The header's kind is not the transport tag the frame came under.
    #[error("malformed message: kind {kind} does not match tag {tag}")]
    KindNotTag {
        /// The header's kind.
        kind: u8,
        /// The transport tag.
        tag: u32,
    },
    /// The header's payload length is not the number of bytes that follow it.
    #[error("malformed message: payload length {declared} but {actual} bytes follow the header")]
    Length {
        /// The length the header gives.
        declared: u64,
        /// The bytes that follow the header.
        actual: usize,
    },
    /// The payload's checksum is not the header's.
    #[error("malformed message: checksum mismatch")]
    Checksum,
    /// The payload does not decode as a message.
    #[error("malformed message: payload of kind {kind}: {detail}")]
    Payload {
        /// The header's kind.
        kind: u8,
        /// The decoder's description.
        detail: String,
    },
    /// Bytes are left over after the message.
    #[error("malformed message: {count} trailing bytes after the message")]
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// The message decoded is of another kind than the frame says.
    #[error("malformed message: a message of kind {message} in a frame of kind {frame}")]
    KindInFrame {
        /// The decoded message's kind.
        message: u32,
        /// The frame's kind.
        frame: u8,
    },
    /// A rectangle of pixels whose count is not its width times its height.
    #[error("malformed message: {width}x{height} rectangle carries {pixels} pixels")]
    PixelCount {
        /// The rectangle's width.
        width: u32,
        /// The rectangle's height.
        height: u32,
        /// The pixels it carries.
        pixels: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::framing::{open_frame, seal, HEADER_BYTES, PROTOCOL_VERSION};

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
            longest_list: 12,
            leaves_skipped_opaque: 13,
            leaves_skipped_mode: 14,
            busy_seconds: 0.25,
        };
        vec![
            Message::Request { finished: vec![] },
            Message::Request {
                finished: vec![3, 4],
            },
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
                item_ids: vec![5],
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
                item_ids: vec![3, 4, 5],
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
            Message::Error {
                item: Some(3),
                message: "leaf 3: truncated brick".into(),
            },
            Message::Error {
                item: None,
                message: String::new(),
            },
            Message::Stop,
            Message::Ready,
            Message::Go,
            Message::Alive,
            Message::Lost {
                rank: 2,
                message: "has not received a message for 2.0 s".into(),
            },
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

    /// `payload` behind a valid header of `kind`.
    fn framed(kind: u8, payload: &[u8]) -> Vec<u8> {
        let mut frame = open_frame(kind, payload.len());
        frame.extend_from_slice(payload);
        seal(&mut frame);
        frame
    }

    /// `v` as postcard's unsigned varint (seven bits a byte, least significant first).
    fn varint(mut v: u64) -> Vec<u8> {
        let mut out = Vec::new();
        while v >= 0x80 {
            out.push((v as u8) | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
        out
    }

    #[test]
    fn the_payload_is_postcard_as_written_by_hand() {
        // Assign (variant 1) of a tile (variant 0) with id 4, x0 1, y0 2, x1 300, y1 40:
        // varints, 300 = 0b10_0101100 in two bytes.
        let m = Message::Assign(WorkItem::Tile {
            id: 4,
            x0: 1,
            y0: 2,
            x1: 300,
            y1: 40,
        });
        let frame = m.encode();
        assert_eq!(&frame[HEADER_BYTES..], &[1, 0, 4, 1, 2, 0xac, 0x02, 40]);
        assert_eq!(frame, framed(2, &[1, 0, 4, 1, 2, 0xac, 0x02, 40]));
    }

    #[test]
    fn a_message_of_another_kind_than_its_frame_is_rejected() {
        // A Stop payload (variant 8) in a frame of kind Go.
        let err = Message::decode(11, &framed(11, &[8])).unwrap_err();
        assert_eq!(
            err,
            DecodeError::KindInFrame {
                message: 9,
                frame: 11
            },
            "{err}"
        );
        assert_eq!(Message::decode(11, &framed(11, &[10])), Ok(Message::Go));
    }

    #[test]
    fn another_protocol_version_is_a_clear_error() {
        let mut frame = Message::Ready.encode();
        frame[4] = PROTOCOL_VERSION + 1;
        let err = Message::decode(Message::Ready.tag(), &frame).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains(&format!("protocol version {}", PROTOCOL_VERSION + 1))
                && text.contains(&format!("speaks version {PROTOCOL_VERSION}")),
            "{text}"
        );
    }

    #[test]
    fn wrong_tag_is_rejected() {
        let frame = Message::Stop.encode();
        assert!(Message::decode(Message::Request { finished: vec![] }.tag(), &frame).is_err());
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
        fn decoding_arbitrary_bytes_never_panics(tag in 0u32..16, bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = Message::decode(tag, &bytes);
        }

        #[test]
        fn arbitrary_payload_behind_a_valid_header_never_panics(kind in 1u8..15, payload in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = Message::decode(u32::from(kind), &framed(kind, &payload));
        }

        #[test]
        fn hostile_lengths_fail_without_allocating_them(claim in (1u64 << 32)..u64::MAX, tail in proptest::collection::vec(any::<u8>(), 0..64)) {
            // A Region (variant 5) of 1x1 claiming `claim` pixels, an Error (variant 7, no
            // item) claiming `claim` bytes, leaves (Assign = variant 1, Leaves = 1) claiming `claim`
            // ids: allocating any claim up front would abort the process.
            for (kind, mut payload) in [(6u8, vec![5, 0, 0, 1, 1]), (8, vec![7, 0]), (2, vec![1, 1, 3, 4])] {
                payload.extend(varint(claim));
                payload.extend_from_slice(&tail);
                prop_assert!(Message::decode(u32::from(kind), &framed(kind, &payload)).is_err());
            }
        }

        #[test]
        fn flipping_any_bit_is_detected(which in 0usize..15, byte in any::<prop::sample::Index>(), bit in 0u8..8) {
            let m = samples()[which].clone();
            let mut frame = m.encode();
            let i = byte.index(frame.len());
            frame[i] ^= 1 << bit;
            prop_assert!(Message::decode(m.tag(), &frame).is_err());
        }
    }
}
