"""The self-contained HTML report: builder, figures and the validation report."""
