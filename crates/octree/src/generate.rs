//! Synthetic volumes, streamed slice by slice.
