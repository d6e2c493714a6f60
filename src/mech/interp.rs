//! The reference interpreter over the kernel IR. (In progress.)
