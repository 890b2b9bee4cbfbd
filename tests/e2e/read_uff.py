"""Reads a hexbench UFF58 export with the third-party reader pyuff and prints a JSON summary
of every set: its header fields as pyuff parsed them and its values (x, re, im).

Usage: python3 read_uff.py FILE
"""
import json
import sys

import numpy as np
import pyuff

uff = pyuff.UFF(sys.argv[1])
sets = uff.read_sets()
if isinstance(sets, dict):
    sets = [sets]
out = []
for s in sets:
    data = np.asarray(s["data"])
    out.append({
        "type": int(s["type"]),
        "func_type": int(s["func_type"]),
        "id1": s["id1"].strip(),
        "id2": s["id2"].strip(),
        "rsp_ent_name": s["rsp_ent_name"].strip(),
        "rsp_node": int(s["rsp_node"]),
        "rsp_dir": int(s["rsp_dir"]),
        "ref_ent_name": s["ref_ent_name"].strip(),
        "ref_node": int(s["ref_node"]),
        "ref_dir": int(s["ref_dir"]),
        "ord_data_type": int(s["ord_data_type"]),
        "abscissa_spec_data_type": int(s["abscissa_spec_data_type"]),
        "abscissa_axis_units_lab": s["abscissa_axis_units_lab"].strip(),
        "ordinate_spec_data_type": int(s["ordinate_spec_data_type"]),
        "ordinate_len_unit_exp": int(s["ordinate_len_unit_exp"]),
        "ordinate_force_unit_exp": int(s["ordinate_force_unit_exp"]),
        "ordinate_axis_units_lab": s["ordinate_axis_units_lab"].strip(),
        "orddenom_spec_data_type": int(s["orddenom_spec_data_type"]),
        "orddenom_len_unit_exp": int(s["orddenom_len_unit_exp"]),
        "orddenom_axis_units_lab": s["orddenom_axis_units_lab"].strip(),
        "complex": bool(np.iscomplexobj(data)),
        "x": [float(v) for v in s["x"]],
        "re": [float(v) for v in np.real(data)],
        "im": [float(v) for v in np.imag(data)],
    })
print(json.dumps(out))
