//! Zeroed pixel buffers whose memory pages are already written when the threads get them.
//!
//! A large `vec![0; n]` comes from the kernel as untouched pages. The first read of such a
//! page maps the shared zero page; the first write after it replaces that mapping, and the
//! kernel then flushes the TLB of every CPU the process runs on (an inter-processor interrupt,
//! on a virtual machine an exit to the hypervisor). A render whose threads read a pixel
//! before writing it (compositing behind what is there, the opacity checks) took one such
//! flush per page: about 8% of a 2-thread render of an 800x800 image in perf. Writing each
//! page once, on one thread, before the threads start costs one plain fault per page instead.

/// Bytes of one memory page (the smallest on the platforms przsweep runs on).
const PAGE_BYTES: usize = 4096;

/// `len` copies of `value` in `recycled`'s memory when it has room (its pages are mapped
/// already: no fault at all), else in a fresh [`written_vec`].
pub fn reuse_or_written_vec<T: Copy>(mut recycled: Vec<T>, value: T, len: usize) -> Vec<T> {
    if recycled.capacity() < len {
        drop(recycled);
        return written_vec(value, len);
    }
    recycled.clear();
    recycled.resize(len, value);
    recycled
}

/// `len` copies of `value`, every page of the buffer written once.
pub fn written_vec<T: Copy>(value: T, len: usize) -> Vec<T> {
    let mut out = vec![value; len];
    let stride = (PAGE_BYTES / std::mem::size_of::<T>().max(1)).max(1);
    for i in (0..len).step_by(stride) {
        // `black_box` hides the value, so the store is not dropped as writing what is there.
        out[i] = std::hint::black_box(value);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{reuse_or_written_vec, written_vec};

    #[test]
    fn holds_the_value_everywhere() {
        for len in [0, 1, 511, 512, 513, 100_000] {
            let v = written_vec([0.0f64; 4], len);
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|p| *p == [0.0; 4]));
        }
        let v = written_vec(7u8, 10_000);
        assert!(v.iter().all(|&b| b == 7));
    }

    #[test]
    fn a_recycled_buffer_is_refilled_in_place_when_it_has_room() {
        let old = vec![5u32; 1000];
        let at = old.as_ptr();
        let v = reuse_or_written_vec(old, 0, 600);
        assert_eq!((v.len(), v.as_ptr()), (600, at));
        assert!(v.iter().all(|&x| x == 0));
        let v = reuse_or_written_vec(v, 1, 5000);
        assert_eq!(v.len(), 5000);
        assert!(v.iter().all(|&x| x == 1));
    }
}
