//! The store: one file of leaf bricks in octree order, written by [`write`] and read by [`Store`].
