"""Writers and matching readers for every output file (checked dtypes and ranges)."""
