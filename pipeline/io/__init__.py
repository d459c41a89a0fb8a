"""File formats: the only code that knows UFF, CSV and Parquet (plus atomic writes)."""
