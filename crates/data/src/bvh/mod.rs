//! BVH reading and writing for any skeleton (SPEC 3.1).
