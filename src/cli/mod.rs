//! Command-line interface (`sylva …`).
