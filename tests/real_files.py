"""What each real file under tests/data holds, as the tests check it."""

#: file -> (outputs, inputs, kind, lines, first Hz, last Hz, warning topics)
LOADS = {
    "ufffiles_jl/dataset58_ufb.ufb": (("1:+X", "1:+Y"), ("22:+X",), "accelerance", 801, 0.0,
                                      200.0, ()),
    "ufffiles_jl/dataset58_FRF.unv": (("1:+Z",), ("56:+Z",), "mobility", 1600, 0.0, 799.5,
                                      ("entity names", "sign flipped", "zero padding",
                                       "kind contradictions")),
    "ufffiles_jl/dataset58_case1_ascii.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 0.0,
                                              200.0, ("interleaved",)),
    "ufffiles_jl/dataset58_case1_binary.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 0.0,
                                               200.0, ("interleaved",)),
    "ufffiles_jl/dataset58_case2_ascii.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 10.0,
                                              997.128, ("interleaved",)),
    "ufffiles_jl/dataset58_case2_binary.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 10.0,
                                               997.128, ("interleaved",)),
    "ufffiles_jl/dataset58_case3_ascii.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 0.0,
                                              200.0, ()),
    "ufffiles_jl/dataset58_case3_binary.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 0.0,
                                               200.0, ()),
    "ufffiles_jl/dataset58_case4_ascii.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 10.0,
                                              1000.0, ()),
    "ufffiles_jl/dataset58_case4_binary.unv": (("1:+X",), ("22:+X",), "accelerance", 801, 10.0,
                                               1000.0, ()),
    "pyuff/measurement.uff": (("1:+X",), ("1:+X", "2:+X", "3:+X"), "accelerance", 1001, 0.0,
                              1000.0, ()),
}
#: file -> fragments the refusal must contain (besides the file name)
REFUSED = {
    "pyuff/Sample_UFF58_ascii.uff": ("no FRF records", "0 (dataset 58: time response)"),
    "pyuff/Sample_UFF58b_bin.uff": ("no FRF records", "0 (dataset 58: time response)"),
    "pyuff/binary8byte.uff": ("no FRF records", "0 (dataset 58: time response)"),
    "pyuff/TestLab_161_164_18_15_82.uff": ("no FRF records", "0 (dataset 151: header)",
                                           "1 (dataset 164: units)", "6 (dataset 82"),
    "pyuff/non_ascii_header.uff": ("record 0: response has no DoF", "entity name 'NONE'",
                                   "dof_labels={0:"),
    "pyuff/sample_dataset58_psd.uff": ("no FRF records", "0 (dataset 58: PSD)"),
    "ufffiles_jl/dataset151_164.unv": ("no FRF records", "1 (dataset 164: units)"),
    "ufffiles_jl/dataset151_bad_format.unv": ("no FRF records", "0 (dataset 151: header)"),
    "ufffiles_jl/dataset55.unv": ("no FRF records", "0 (dataset 55: data at nodes)"),
    "ufffiles_jl/dataset55_bad_format.unv": ("no FRF records", "0 (dataset 55: data at nodes)"),
    "ufffiles_jl/dataset58_coh.unv": ("no FRF records", "0 (dataset 58: coherence)"),
    "ufffiles_jl/dataset58_spectrum.unv": ("no FRF records", "0 (dataset 58: spectrum)"),
    "ufffiles_jl/dataset58_time.unv": ("no FRF records", "0 (dataset 58: time response)"),
    "ufffiles_jl/unsupported_dataset.unv": ("no FRF records", "1 (dataset 1859: unsupported"),
}
CSV_COMPANIONS = {f"pyuff/meas_point_{i}.txt" for i in (1, 2, 3)}  # see test_io_csv.py
