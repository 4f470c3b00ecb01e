"""One module per library, each the same small interface (see `base.Backend`)."""
