"""The bad-input battery: hundreds of broken inputs for every command, built at test time.

A case is ``(id, setup)``: ``setup(folder)`` writes the case's input files into
``folder`` (copies of the samples, mutated) and returns the command line, e.g.
``["transfer", "hero.usda", "m.usda", "--smile", "knowing", "-o", "out.usda"]``
(relative paths resolve against ``folder``). ``tests/test_battery.py`` runs each
one through ``usdsmile.cli.main`` and checks the outcome.

Every case is bad on purpose: the command must refuse it (exit 1 or 2) with one
clear line. The mutations are those a studio meets: attributes deleted or of the
wrong type, NaN/inf/huge numbers, empty meshes, two-vertex faces, bad rotation
orders, latin-1 text, truncated crate files, bad key-point files, bad flags.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
HERO = (SAMPLES / "hero.usda").read_text()
TABLE4 = (SAMPLES / "paper_table4.csv").read_text()
PROFILE = (SAMPLES / "source" / "keypoints_mediapipe468.json").read_text()

Case = tuple[str, Callable[[Path], list[str]]]


def _sub(pattern: str, repl: str, count: int = 1) -> Callable[[str], str]:
    def mutate(text: str) -> str:
        new, n = re.subn(pattern, repl, text, count=count, flags=re.M)
        assert n, f"mutation {pattern!r} matched nothing"
        return new
    return mutate


def _points(value: str) -> Callable[[str], str]:
    """Replace the first coordinate of the mesh's points with ``value``."""
    return _sub(r"(point3f\[\] points = \[\()[^,]+", r"\g<1>" + value)


def _keypoint(label: str, attr_pattern: str, repl: str) -> Callable[[str], str]:
    """Edit an attribute line inside the SmileKeyPoint ``label``."""
    def mutate(text: str) -> str:
        start = text.index(f'def SmileKeyPoint_1 "{label}"')
        end = text.index("}", start)
        block, n = re.subn(attr_pattern, repl, text[start:end], count=1, flags=re.M)
        assert n, (label, attr_pattern)
        return text[:start] + block + text[end:]
    return mutate


def _drop_keypoint(label: str) -> Callable[[str], str]:
    def mutate(text: str) -> str:
        start = text.index(f'def SmileKeyPoint_1 "{label}"')
        end = text.index("}", start) + 1
        return text[:start] + text[end:]
    return mutate


def _set_attr(attr: str, repl: str, smile: str = "knowing") -> Callable[[str], str]:
    """Replace the value of ``smileSet:SMILE:ATTR`` (``repl`` is the whole right-hand side)."""
    return _sub(rf"^(\s*uniform \S+ smileSet:{smile}:{re.escape(attr)} = ).*$", r"\g<1>" + repl)


def _set_type(attr: str, decl: str, smile: str = "knowing") -> Callable[[str], str]:
    """Give ``smileSet:SMILE:ATTR`` another declaration (type and value)."""
    return _sub(rf"^(\s*)uniform \S+ smileSet:{smile}:{re.escape(attr)} = .*$",
                rf"\g<1>uniform {decl.replace('NAME', f'smileSet:{smile}:{attr}')}")


# every mutation makes the asset invalid for validate and for a command that reads its rig
MUTATIONS: dict[str, Callable[[str], str]] = {
    "points_nan": _points("nan"),
    "points_inf": _points("inf"),
    "points_-inf": _points("-inf"),
    "points_huge": _points("1e38"),
    "points_empty": _sub(r"point3f\[\] points = \[.*\]$", "point3f[] points = []"),
    "points_deleted": _sub(r"^\s*point3f\[\] points = .*$\n", ""),
    "points_as_string": _sub(r"point3f\[\] points = \[.*\]$", 'string points = "no points"'),
    "points_as_int": _sub(r"point3f\[\] points = \[.*\]$", "int[] points = [1, 2, 3]"),
    "mesh_empty": _sub(r'(?s)def Mesh "Face"\n    \{.*?\n    \}', 'def Mesh "Face"\n    {\n    }', count=1),
    "counts_two": _sub(r"(int\[\] faceVertexCounts = \[)3, 3", r"\g<1>2, 4"),
    "counts_zero": _sub(r"(int\[\] faceVertexCounts = \[)3, 3", r"\g<1>0, 6"),
    "counts_negative": _sub(r"(int\[\] faceVertexCounts = \[)3, 3", r"\g<1>-3, 9"),
    "counts_sum": _sub(r"(int\[\] faceVertexCounts = \[)3,", r"\g<1>4,"),
    "counts_deleted": _sub(r"^\s*int\[\] faceVertexCounts = .*$\n", ""),
    "indices_past": _sub(r"(int\[\] faceVertexIndices = \[)356", r"\g<1>999999"),
    "indices_negative": _sub(r"(int\[\] faceVertexIndices = \[)356", r"\g<1>-5"),
    "indices_empty": _sub(r"int\[\] faceVertexIndices = \[.*\]$", "int[] faceVertexIndices = []"),
    "degenerate_face": _sub(r"(int\[\] faceVertexIndices = \[)356, 3812, 3811", r"\g<1>356, 356, 356"),
    "mesh_collapsed": lambda t: re.sub(r"(point3f\[\] points = \[).*\]$",
                                       lambda m: m.group(1) + ", ".join(["(1, 2, 3)"] * 6801) + "]", t,
                                       count=1, flags=re.M),
    "rig_mesh_missing": _sub(r"rel mesh = </Hero/Face>", "rel mesh = </Hero/Nothing>"),
    "rig_mesh_not_mesh": _sub(r"rel mesh = </Hero/Face>", "rel mesh = </Hero/LeftEye>"),
    "rig_mesh_none": _sub(r"^\s*rel mesh = </Hero/Face>$\n", ""),
    "frame_nan": _sub(r"faceFrame = \( \(1,", "faceFrame = ( (nan,"),
    "frame_singular": _sub(r"faceFrame = \(.*\)$", "faceFrame = ( (0, 0, 0, 0), (0, 0, 0, 0), (0, 0, 0, 0), (0, 0, 0, 1) )"),
    "frame_deleted": _sub(r"^\s*uniform matrix4d faceFrame = .*$\n", ""),
    "frame_shear": _sub(r"faceFrame = \( \(1, 0, 0, 0\)", "faceFrame = ( (1, 5, 0, 0)"),
    "kp_missing_LA": _drop_keypoint("LA"),
    "kp_missing_J": _drop_keypoint("J"),
    "kp_neutral_nan": _keypoint("LB", r"neutralPosition = \([^)]*\)", "neutralPosition = (nan, 0, 0)"),
    "kp_neutral_inf": _keypoint("K", r"neutralPosition = \([^)]*\)", "neutralPosition = (0, -inf, 0)"),
    "kp_neutral_deleted": _keypoint("LC", r"^\s*uniform point3d neutralPosition = .*$\n", ""),
    "kp_vertex_past": _keypoint("LA", r"vertexIndices = \[336\]", "vertexIndices = [9999999]"),
    "kp_vertex_negative": _keypoint("LA", r"vertexIndices = \[336\]", "vertexIndices = [-1]"),
    "kp_vertex_empty": _keypoint("LA", r"vertexIndices = \[336\]", "vertexIndices = []"),
    "kp_weights_nan": _keypoint("LA", r"weights = \[1\]", "weights = [nan]"),
    "kp_weights_zero": _keypoint("LA", r"weights = \[1\]", "weights = [0]"),
    "kp_weights_count": _keypoint("LA", r"weights = \[1\]", "weights = [0.5, 0.5]"),
    "kp_binding_bogus": _keypoint("LB", r'binding = "vertex"', 'binding = "glue"'),
    "kp_eye_missing": _keypoint("LH", r"rel eye = </Hero/LeftEye>", "rel eye = </Hero/NoEye>"),
    "kp_eye_sphere": _keypoint("LH", r"rel eye = </Hero/LeftEye>", "rel eye = </Hero/LeftEye/Ball>"),
    "kp_same_place": _keypoint("RA", r"vertexIndices = \[107\]", "vertexIndices = [336]"),
    "kp_coincide_LR": lambda t: _keypoint("RD", r"neutralPosition = \([^)]*\)",
                                          "neutralPosition = (1.9007692337036133, 0, 0)")(t),
    "set_params_nan": _set_attr("parameters", "[(nan, 0, 0)" + ", (0, 0, 0)" * 19 + "]"),
    "set_params_inf": _set_attr("parameters", "[(inf, 0, 0)" + ", (0, 0, 0)" * 19 + "]"),
    "set_params_huge": _set_attr("parameters", "[(1e300, 0, 0)" + ", (0, 0, 0)" * 19 + "]"),
    "set_params_short": _set_attr("parameters", "[(0, 0, 0), (0, 0, 0)]"),
    "set_params_string": _set_type("parameters", 'string NAME = "smile"'),
    "set_params_deleted": _sub(r"^\s*uniform double3\[\] smileSet:knowing:parameters = .*$\n", ""),
    "set_keypoints_unknown": _set_attr("keyPoints", '["ZZ"' + ', "LB"' * 19 + "]"),
    "set_keypoints_dup": _set_attr("keyPoints", '["LA", "LA", "LC", "RA", "RB", "RC", "LD", "LE", "LF", "LG", '
                                                '"RD", "RE", "RF", "RG", "LH", "RH", "LI", "RI", "J", "K"]'),
    "set_rotation_nan": _set_attr("rotation", "(nan, 7, 3)"),
    "set_rotation_inf": _set_attr("rotation", "(-4, inf, 3)"),
    "set_rotation_huge": _set_attr("rotation", "(1e300, 7, 3)"),
    "set_rotation_range": _set_attr("rotation", "(-4, 7, 100000)"),
    "set_rotation_string": _set_type("rotation", 'string NAME = "up"'),
    "set_order_bogus": _set_attr("rotationOrder", '"QQQ"'),
    "set_order_lower": _set_attr("rotationOrder", '"xyz"'),
    "set_mode_bogus": _set_attr("mode", '"fancy"'),
    "set_smiling_short": _set_attr("smilingPositions", "[(0, 0, 0)]"),
    "set_smiling_nan": _sub(r"(smileSet:knowing:smilingPositions = \[\()[^,]+", r"\g<1>nan"),
    "set_fallbacks_bad": _set_attr("paperFallbacks", '["J.w", "nothing"]'),
    "set_schema_dangling": _sub(r'"SmileSetAPI_1:knowing"', '"SmileSetAPI_1:knowing", "SmileSetAPI_1:ghost"'),
    "set_schema_future": _sub(r'"SmileSetAPI_1:knowing"', '"SmileSetAPI_4:knowing"'),
    "set_units_deleted": _sub(r"^\s*uniform int smileSet:knowing:unitsVersion = .*$\n", ""),
    "set_units_unknown": _set_attr("unitsVersion", "9"),
    "set_units_string": _set_type("unitsVersion", 'string NAME = "1"'),
    "rig_type_wrong": _sub(r'def SmileRig_1 "SmileRig"', 'def Xform "SmileRig"'),
    "rig_type_future": _sub(r'def SmileRig_1 "SmileRig"', 'def SmileRig_2 "SmileRig"'),
    "kp_type_future": _sub(r'def SmileKeyPoint_1 "LI"', 'def SmileKeyPoint_2 "LI"'),
    "rig_twice": lambda t: t.replace('def SmileRig_1 "SmileRig"', 'def SmileRig_1 "SmileRig2" (\n'
                                     '        prepend apiSchemas = ["SmileSetAPI_1:knowing"]\n    )\n    {\n'
                                     '        rel mesh = </Hero/Face>\n    }\n\n    def SmileRig_1 "SmileRig"', 1),
    "latin1_doc": lambda t: t.replace('doc = "usdsmile sample hero', 'doc = "caf\udce9 hero', 1),
    "garbage_middle": _sub(r'def Xform "LeftEye"', 'def Xform "LeftEye" %$#@{'),
    "unclosed_brace": lambda t: t[: t.rindex("}")],
    "not_usda_header": _sub(r"^#usda 1.0", "#usdb 9.9"),
}

# transfer reads SRC's rig and smile sets, not its mesh nor the key points' bindings on it
NOT_READ_BY_TRANSFER_FROM = ("points_", "mesh_", "counts_", "indices_", "degenerate_", "rig_mesh_", "kp_vertex_",
                             "kp_weights_zero", "kp_weights_count", "kp_eye_", "kp_same_place", "kp_coincide")

# inputs that are odd but usable: a command may succeed on them (its output must then validate)
TOLERATED = {
    "degenerate_face": "a zero-area triangle (repeated vertex) is common in studio meshes; the solve copes",
    "kp_eye_sphere": "a Sphere is Xformable: a pupil may follow it",
    "points_huge": "1e38 is a finite float; the face is absurd but computable",
    "set_fallbacks_bad": "a fapu set ignores paperFallbacks; validate does too",
    "usdc-flipped_mid": "the flipped bytes land in array data that is still valid",
    "measure_pose-t4_degenerate": "a smiling pose may have any shape; only the neutral one sets the units",
    "flags-measure_table4_twice": "a Table 4 file as SMILING gives its neutral columns: a zero smile",
}


def tolerated(case_id: str) -> bool:
    """Whether exit 0 is a right answer for ``case_id`` (its output must still validate)."""
    return case_id in TOLERATED or case_id.split("-", 1)[-1] in TOLERATED

# bytes-level damage (of the .usda text or of a .usdc crate made from it)
def _truncate(fraction: float) -> Callable[[bytes], bytes]:
    return lambda data: data[: int(len(data) * fraction)]


def _flip(at: float) -> Callable[[bytes], bytes]:
    def mutate(data: bytes) -> bytes:
        i = int(len(data) * at)
        return data[:i] + bytes(b ^ 0xFF for b in data[i:i + 64]) + data[i + 64:]
    return mutate


BYTE_MUTATIONS: dict[str, Callable[[bytes], bytes]] = {
    "empty": lambda d: b"",
    "truncated_1": _truncate(0.01),
    "truncated_half": _truncate(0.5),
    "truncated_99": _truncate(0.99),
    "flipped_head": _flip(0.0),
    "flipped_mid": _flip(0.5),
    "zeros": lambda d: bytes(len(d) // 100),
    "random_bytes": lambda d: bytes((i * 7919 + 13) % 256 for i in range(4096)),
}


def _write_mutant(folder: Path, name: str, mutation: str) -> str:
    text = MUTATIONS[mutation](HERO)
    (folder / name).write_bytes(text.encode("utf-8", "surrogateescape"))
    return name


def _crate(folder: Path, name: str) -> Path:
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(SAMPLES / "hero.usda"))
    layer.Export(str(folder / name))
    return folder / name


def _copy(folder: Path, *names: str) -> None:
    for name in names:
        shutil.copy(SAMPLES / name, folder / name)


def asset_cases() -> list[Case]:
    """Each mutated asset through the commands that read an asset."""
    cases: list[Case] = []
    commands = {
        "validate": lambda m: ["validate", m],
        "transfer_into": lambda m: ["transfer", "hero.usda", m, "--smile", "knowing", "-o", "out.usda"],
        "transfer_from": lambda m: ["transfer", m, "villain.usda", "--smile", "knowing", "-o", "out.usda"],
        "bake": lambda m: ["bake", m, "--smile", "knowing", "-o", "out.usda"],
        "measure": lambda m: ["measure", m, "hero.usda", "--smile", "knowing", "--into", "villain.usda",
                              "-o", "out.usda"],
    }

    for mutation in MUTATIONS:
        for cmd, argv in commands.items():
            if cmd == "transfer_from" and mutation.startswith(NOT_READ_BY_TRANSFER_FROM):
                continue
            def setup(folder: Path, mutation=mutation, argv=argv) -> list[str]:
                _copy(folder, "hero.usda", "villain.usda")
                return argv(_write_mutant(folder, "m.usda", mutation))
            cases.append((f"{cmd}-{mutation}", setup))
    for mutation, fn in BYTE_MUTATIONS.items():
        for kind in ("usda", "usdc"):
            for cmd in ("validate", "transfer_into", "bake", "inspect"):
                def setup(folder: Path, fn=fn, kind=kind, cmd=cmd) -> list[str]:
                    _copy(folder, "hero.usda", "villain.usda")
                    src = (SAMPLES / "hero.usda").read_bytes() if kind == "usda" else \
                        _crate(folder, "c.usdc").read_bytes()
                    (folder / "c.usdc").unlink(missing_ok=True)
                    name = f"m.{kind}"
                    (folder / name).write_bytes(fn(src))
                    if cmd == "inspect":
                        return ["inspect", name, "-o", "out.png"]
                    return commands[cmd](name)
                cases.append((f"{cmd}-{kind}-{mutation}", setup))
    return cases


def _json(doc) -> str:
    return json.dumps(doc)


def _profile_with(**changes) -> str:
    doc = json.loads(PROFILE)
    for label, value in changes.items():
        if value is None:
            doc["keypoints"].pop(label, None)
        else:
            doc["keypoints"][label] = value
    return json.dumps(doc)


_TABLE4_ROWS = TABLE4.splitlines()


def _table4(replace: dict[str, str] | None = None, drop: tuple[str, ...] = ()) -> str:
    out = []
    for line in _TABLE4_ROWS:
        label = line.split(",", 1)[0]
        if label in drop:
            continue
        out.append((replace or {}).get(label, line))
    return "\n".join(out) + "\n"


KEYPOINT_FILES: dict[str, tuple[str, str]] = {  # name -> (suffix, text)
    "json_superscript": (".json", _profile_with(LA={"vertex": "\u00b2"})),
    "json_double_minus": (".json", _profile_with(LA={"vertex": "--1"})),
    "json_huge_int": (".json", _profile_with(LA={"vertex": int("9" * 4300)})),
    "json_huge_int_str": (".json", _profile_with(LA={"vertex": "9" * 4300})),
    "json_vertex_float": (".json", _profile_with(LA={"vertex": 3.5})),
    "json_vertex_negative": (".json", _profile_with(LA={"vertex": -3})),
    "json_vertex_past": (".json", _profile_with(LA={"vertex": 10 ** 9})),
    "json_vertex_bool": (".json", _profile_with(LA={"vertex": True})),
    "json_missing_J": (".json", _profile_with(J=None)),
    "json_same_vertex": (".json", _profile_with(RA={"vertex": 336})),
    "json_position_nan": (".json", _profile_with(LA={"position": ["nan", 0, 0]})),
    "json_position_two": (".json", _profile_with(LA={"position": [1, 2]})),
    "json_position_huge": (".json", _profile_with(LA={"position": [1e300, 0, 0]})),
    "json_label_O": (".json", _profile_with(O={"vertex": 1})),
    "json_label_bad": (".json", _profile_with(**{"L A": {"vertex": 1}})),
    "json_no_field": (".json", _profile_with(LA={"meaning": "nothing"})),
    "json_not_object": (".json", "[1, 2, 3]"),
    "json_syntax": (".json", '{"keypoints": {"LA": 336,}}'),
    "json_deep": (".json", "[" * 100000 + "]" * 100000),
    "json_duplicate": (".json", PROFILE.replace('"LB": {"vertex": 334', '"LA": {"vertex": 334', 1)),
    "json_rotation_order": (".json", '{"keypoints": {"LA": [1, 2, 3]}, "rotation_order": "ABC"}'),
    "json_rotation_nan": (".json", '{"keypoints": {"LA": [1, 2, 3]}, "rotation": [NaN, 0, 0]}'),
    "json_empty": (".json", "{}"),
    "json_bom_garbage": (".json", "\ufeff\x00\x01"),
    "csv_header": (".csv", "name,v\nLA,1\n"),
    "csv_columns": (".csv", "label,vertex\nLA,1,2\n"),
    "csv_duplicate": (".csv", "label,vertex\nLA,1\nLA,2\n"),
    "csv_superscript": (".csv", "label,vertex\nLA,\u00b2\n"),
    "csv_double_minus": (".csv", "label,vertex\nLA,--1\n"),
    "csv_huge_int": (".csv", "label,vertex\nLA," + "9" * 4300 + "\n"),
    "csv_nan": (".csv", "label,x,y,z\nLA,nan,0,0\n"),
    "csv_quote": (".csv", 'label,vertex\n"LA,1\n'),
    "csv_nul": (".csv", "label,vertex\nLA,1\x00\n"),
    "csv_only_comments": (".csv", "# nothing here\n"),
    "t4_missing_LA": (".csv", _table4(drop=("LA",))),
    "t4_rotation_nan": (".csv", _table4({"Rotate": "Rotate,0,0,0,nan,0,0"})),
    "t4_rotation_huge": (".csv", _table4({"Rotate": "Rotate,0,0,0,1e300,0,0"})),
    "t4_neutral_rotated": (".csv", _table4({"Rotate": "Rotate,1,0,0,-20,0,0"})),
    "t4_smiling_nan": (".csv", _table4({"LA": "LA,6.87,7.22,6.30,nan,8.37,5.58"})),
    "t4_degenerate": (".csv", _table4({"RD": "RD,8.09,-0.04,-0.62,7.88,-0.05,-0.78",
                                       "RF": "RF,18.62,1.51,-2.32,18.54,1.36,-1.56"})),
    "t4_duplicate": (".csv", _table4({"LB": "LA,6.87,7.22,6.30,6.54,8.37,5.58"})),
    "latin1": (".csv", "label,vertex\nL\u00c9,1\n"),  # written as latin-1 below
}


def keypoint_cases() -> list[Case]:
    cases: list[Case] = []
    for name, (suffix, text) in KEYPOINT_FILES.items():
        def write(folder: Path, name=name, suffix=suffix, text=text) -> str:
            path = folder / f"k{suffix}"
            path.write_bytes(text.encode("latin-1" if name == "latin1" else "utf-8"))
            return path.name

        def author(folder: Path, write=write) -> list[str]:
            _copy(folder, "villain.usda")
            return ["author", "villain.usda", "--mesh", "/Villain/Face", "--keypoints", write(folder),
                    "-o", "out.usda"]

        def measure_two(folder: Path, write=write) -> list[str]:
            _copy(folder, "villain.usda")
            return ["measure", write(folder), "--smile", "warm", "--into", "villain.usda", "-o", "out.usda"]

        def measure_posed(folder: Path, write=write) -> list[str]:
            _copy(folder, "villain.usda")
            return ["measure", write(folder), "--smile", "warm", "--into", "villain.usda", "--posed",
                    "--rotation", "nan,0,0", "-o", "out.usda"]

        def measure_pose(folder: Path, write=write) -> list[str]:
            _copy(folder, "villain.usda", "paper_table4.csv")
            return ["measure", "paper_table4.csv", write(folder), "--smile", "warm", "--into",
                    "villain.usda", "-o", "out.usda"]

        cases += [(f"author-{name}", author), (f"measure-{name}", measure_two),
                  (f"measure_posed-{name}", measure_posed), (f"measure_pose-{name}", measure_pose)]
    return cases


def _with(*names: str, argv: list[str]) -> Callable[[Path], list[str]]:
    def setup(folder: Path) -> list[str]:
        _copy(folder, *names)
        return list(argv)
    return setup


H, V = "hero.usda", "villain.usda"
FLAG_CASES: dict[str, tuple[tuple[str, ...], list[str]]] = {
    "no_command": ((), []),
    "unknown_command": ((), ["frobnicate"]),
    "catalogue_unknown": ((), ["catalogue", "grumpy-ish"]),
    "catalogue_number": ((), ["catalogue", "33"]),
    "catalogue_zero": ((), ["catalogue", "0"]),
    "catalogue_huge": ((), ["catalogue", "9" * 5000]),
    "catalogue_empty": ((), ["catalogue", ""]),
    "catalogue_nul": ((), ["catalogue", "know\x00ing"]),
    "catalogue_flag": ((), ["catalogue", "--nope"]),
    "schema_path_arg": ((), ["schema-path", "extra"]),
    "author_no_mesh": ((V,), ["author", V, "--profile", "mediapipe468"]),
    "author_wrong_mesh": ((V,), ["author", V, "--mesh", "/Nope", "--profile", "mediapipe468", "-o", "o.usda"]),
    "author_mesh_xform": ((V,), ["author", V, "--mesh", "/Villain", "--profile", "mediapipe468", "-o", "o.usda"]),
    "author_mesh_badpath": ((V,), ["author", V, "--mesh", "not a path", "--profile", "mediapipe468", "-o", "o.usda"]),
    "author_missing_kp": ((V,), ["author", V, "--mesh", "/Villain/Face", "--keypoints", "none.json", "-o", "o.usda"]),
    "author_kp_folder": ((V,), ["author", V, "--mesh", "/Villain/Face", "--keypoints", ".", "-o", "o.usda"]),
    "author_out_txt": ((V,), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468", "-o", "o.txt"]),
    "author_out_folder": ((V,), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468", "-o", "nodir/o.usda"]),
    "author_rig_badpath": ((V,), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468",
                                  "--rig", "bad path", "-o", "o.usda"]),
    "author_long_name": ((V,), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468",
                                "-o", "x" * 300 + ".usda"]),
    "author_missing_face": ((), ["author", "none.usda", "--mesh", "/A", "--profile", "mediapipe468"]),
    "measure_no_into": ((H,), ["measure", H, H, "--smile", "warm"]),
    "measure_bad_rotation": ((H, V), ["measure", H, H, "--smile", "warm", "--into", V, "--rotation", "1,2"]),
    "measure_rotation_words": ((H, V), ["measure", H, H, "--smile", "warm", "--into", V, "--rotation", "a,b,c"]),
    "measure_rotation_nan": ((V, "paper_table4.csv"), ["measure", "paper_table4.csv", "--smile", "warm", "--into",
                                                       V, "--posed", "--rotation", "nan,0,0", "-o", "o.usda"]),
    "measure_rotation_inf": ((V, "paper_table4.csv"), ["measure", "paper_table4.csv", "--smile", "warm", "--into",
                                                       V, "--posed", "--rotation", "inf,0,0", "-o", "o.usda"]),
    "measure_rotation_huge": ((V, "paper_table4.csv"), ["measure", "paper_table4.csv", "--smile", "warm", "--into",
                                                        V, "--rotation", "1e300,0,0", "-o", "o.usda"]),
    "measure_posed_no_rotation": ((H, V), ["measure", H, H, "--smile", "warm", "--into", V, "--posed", "-o", "o.usda"]),
    "measure_bad_order": ((H, V), ["measure", H, H, "--smile", "warm", "--into", V, "--rotation-order", "QQQ"]),
    "measure_bad_mode": ((H, V), ["measure", H, H, "--smile", "warm", "--into", V, "--mode", "magic"]),
    "measure_unknown_smile": ((H, V), ["measure", H, H, "--smile", "grumpy", "--into", V, "-o", "o.usda"]),
    "measure_custom_bad": ((H, V), ["measure", H, H, "--smile", "9 lives", "--custom", "--into", V, "-o", "o.usda"]),
    "measure_into_missing": ((H,), ["measure", H, H, "--smile", "warm", "--into", "none.usda", "-o", "o.usda"]),
    "measure_one_asset": ((H, V), ["measure", H, "--smile", "warm", "--into", V, "-o", "o.usda"]),
    "measure_table4_twice": ((V, "paper_table4.csv"), ["measure", "paper_table4.csv", "paper_table4.csv",
                                                       "--smile", "warm", "--into", V, "-o", "o.usda"]),
    "transfer_same": ((H,), ["transfer", H, H, "--smile", "knowing"]),
    "transfer_unknown_smile": ((H, V), ["transfer", H, V, "--smile", "grumpy", "-o", "o.usda"]),
    "transfer_absent_smile": ((H, V), ["transfer", H, V, "--smile", "warm", "-o", "o.usda"]),
    "transfer_bad_mode": ((H, V), ["transfer", H, V, "--smile", "knowing", "--mode", "x"]),
    "transfer_no_smile": ((H, V), ["transfer", H, V]),
    "transfer_out_is_src": ((H, V), ["transfer", H, V, "--smile", "knowing", "-o", V]),
    "transfer_out_ext": ((H, V), ["transfer", H, V, "--smile", "knowing", "-o", "o.png"]),
    "transfer_out_dir": ((H, V), ["transfer", H, V, "--smile", "knowing", "-o", "."]),
    "transfer_long_name": ((H, V), ["transfer", H, V, "--smile", "knowing", "-o", "é" * 200 + ".usda"]),
    "transfer_src_missing": ((V,), ["transfer", "none.usda", V, "--smile", "knowing", "-o", "o.usda"]),
    "transfer_src_txt": ((V,), ["transfer", "README.txt", V, "--smile", "knowing", "-o", "o.usda"]),
    "validate_nothing": ((), ["validate"]),
    "validate_missing": ((), ["validate", "none.usda"]),
    "validate_bad_rule": ((H,), ["validate", H, "--rules", "nosuchrule"]),
    "validate_jobs": ((H,), ["validate", H, "--jobs", "-3"]),
    "validate_jobs_word": ((H,), ["validate", H, "--jobs", "many"]),
    "validate_junit_dir": ((H,), ["validate", "--junit", "nodir/x.xml", H]),
    "validate_empty_glob": ((), ["validate", "*.usdz"]),
    "bake_no_smile": ((H,), ["bake", H]),
    "bake_unknown_smile": ((H,), ["bake", H, "--smile", "grumpy", "-o", "o.usda"]),
    "bake_absent_smile": ((H,), ["bake", H, "--smile", "warm", "-o", "o.usda"]),
    "bake_frames_bad": ((H,), ["bake", H, "--smile", "knowing", "--frames", "1-48"]),
    "bake_frames_reversed": ((H,), ["bake", H, "--smile", "knowing", "--frames", "48:1"]),
    "bake_frames_huge": ((H,), ["bake", H, "--smile", "knowing", "--frames", "1:1000000000"]),
    "bake_frames_digits": ((H,), ["bake", H, "--smile", "knowing", "--frames", "1:" + "9" * 5000]),
    "bake_range_huge": ((H,), ["bake", H, "--smile", "knowing:1-1000000000", "-o", "o.usda"]),
    "bake_range_overlap": ((H,), ["bake", H, "--smile", "knowing:1-24,paper_table4:20-40", "-o", "o.usda"]),
    "bake_range_one": ((H,), ["bake", H, "--smile", "knowing:5-5", "-o", "o.usda"]),
    "bake_range_garbage": ((H,), ["bake", H, "--smile", "knowing:a-b", "-o", "o.usda"]),
    "bake_range_empty_item": ((H,), ["bake", H, "--smile", "knowing:1-24,,", "-o", "o.usda"]),
    "bake_fps_zero": ((H,), ["bake", H, "--smile", "knowing", "--fps", "0"]),
    "bake_fps_nan": ((H,), ["bake", H, "--smile", "knowing", "--fps", "nan"]),
    "bake_fps_inf": ((H,), ["bake", H, "--smile", "knowing", "--fps", "inf"]),
    "bake_fps_tiny": ((H,), ["bake", H, "--smile", "knowing", "--fps", "1e-300", "-o", "o.usda"]),
    "bake_fps_huge": ((H,), ["bake", H, "--smile", "knowing", "--fps", "1e300", "-o", "o.usda"]),
    "bake_onset_huge": ((H,), ["bake", H, "--smile", "knowing", "--onset", "1e300", "-o", "o.usda"]),
    "bake_onset_big": ((H,), ["bake", H, "--smile", "knowing", "--onset", "1e9", "-o", "o.usda"]),
    "bake_onset_nan": ((H,), ["bake", H, "--smile", "knowing", "--onset", "nan", "-o", "o.usda"]),
    "bake_onset_negative": ((H,), ["bake", H, "--smile", "knowing", "--onset", "-1", "-o", "o.usda"]),
    "bake_offset_inf": ((H,), ["bake", H, "--smile", "knowing", "--offset", "inf", "-o", "o.usda"]),
    "bake_offset_huge": ((H,), ["bake", H, "--smile", "knowing", "--offset", "1e300", "-o", "o.usda"]),
    "bake_curve": ((H,), ["bake", H, "--smile", "knowing", "--curve", "wobbly"]),
    "bake_as": ((H,), ["bake", H, "--smile", "knowing", "--as", "mesh"]),
    "bake_pivot_bad": ((H,), ["bake", H, "--smile", "knowing", "--pivot", "1,2", "-o", "o.usda"]),
    "bake_pivot_nan": ((H,), ["bake", H, "--smile", "knowing", "--pivot", "nan,0,0", "-o", "o.usda"]),
    "bake_pivot_label": ((H,), ["bake", H, "--smile", "knowing", "--pivot", "ZZ", "-o", "o.usda"]),
    "bake_out_self": ((H,), ["bake", H, "--smile", "knowing", "-o", H]),
    "bake_out_long": ((H,), ["bake", H, "--smile", "knowing", "-o", "b" * 256 + ".usda"]),
    "inspect_size_bad": ((H,), ["inspect", H, "--size", "huge", "-o", "o.png"]),
    "inspect_size_big": ((H,), ["inspect", H, "--size", "100000x100000", "-o", "o.png"]),
    "inspect_size_zero": ((H,), ["inspect", H, "--size", "0x0", "-o", "o.png"]),
    "inspect_turntable_neg": ((H,), ["inspect", H, "--turntable", "-1", "-o", "o.png"]),
    "inspect_turntable_word": ((H,), ["inspect", H, "--turntable", "ten", "-o", "o.png"]),
    "inspect_turntable_huge": ((H,), ["inspect", H, "--turntable", "100000", "-o", "o.png"]),
    "inspect_view": ((H,), ["inspect", H, "--view", "top", "-o", "o.png"]),
    "inspect_ext": ((H,), ["inspect", H, "-o", "o.gif"]),
    "inspect_unknown_smile": ((H,), ["inspect", H, "--smile", "grumpy", "-o", "o.png"]),
    "inspect_compare_missing": ((H,), ["inspect", H, "--compare", "none.usda", "-o", "o.png"]),
    "inspect_missing": ((), ["inspect", "none.usda", "-o", "o.png"]),
    "inspect_pattern": ((H,), ["inspect", H, "--turntable", "3", "-o", "o.%04d.%04d.png"]),
}


FLAG_CASES.update({  # the rig flags, --dry-run and --json (issue 12's CLI sweep)
    "transfer_src_rig_badpath": ((H, V), ["transfer", H, V, "--smile", "knowing", "--src-rig", "bad path",
                                          "-o", "o.usda"]),
    "transfer_dst_rig_missing": ((H, V), ["transfer", H, V, "--smile", "knowing", "--dst-rig", "/Villain/Nope",
                                          "-o", "o.usda"]),
    "transfer_dst_rig_mesh": ((H, V), ["transfer", H, V, "--smile", "knowing", "--dst-rig", "/Villain/Face"]),
    "transfer_dst_rig_property": ((H, V), ["transfer", H, V, "--smile", "knowing", "--dst-rig",
                                           "/Villain/SmileRig.faceFrame"]),
    "transfer_dst_rig_root": ((H, V), ["transfer", H, V, "--smile", "knowing", "--dst-rig", "/"]),
    "transfer_same_rig": ((H,), ["transfer", H, H, "--smile", "knowing", "--src-rig", "/Hero",
                                 "--dst-rig", "/Hero/SmileRig"]),
    "transfer_same_rig_dry": ((H,), ["transfer", H, H, "--smile", "knowing", "--src-rig", "/Hero/SmileRig",
                                     "--dst-rig", "/Hero/SmileRig", "--dry-run", "--json"]),
    "transfer_json_absent": ((H, V), ["transfer", H, V, "--smile", "warm", "--json"]),
    "measure_rig_missing": ((V, "paper_table4.csv"), ["measure", "paper_table4.csv", "--smile", "warm", "--into", V,
                                                      "--rig", "/Villain/Nope", "-o", "o.usda"]),
    "measure_rig_badpath": ((V, "paper_table4.csv"), ["measure", "paper_table4.csv", "--smile", "warm", "--into", V,
                                                      "--rig", "Villain", "--dry-run"]),
    "measure_pose_rig_missing": ((H, V), ["measure", H, H, "--smile", "warm", "--into", V, "--pose-rig", "/Nope",
                                          "-o", "o.usda"]),
    "measure_dry_json_unknown": ((H, V), ["measure", H, H, "--smile", "grumpy", "--into", V, "--dry-run", "--json"]),
    "bake_rig_badpath": ((H,), ["bake", H, "--smile", "knowing", "--rig", "Hero/SmileRig", "-o", "o.usda"]),
    "bake_rig_missing": ((H,), ["bake", H, "--smile", "knowing", "--rig", "/Hero/Nope", "-o", "o.usda"]),
    "bake_rig_eye": ((H,), ["bake", H, "--smile", "knowing", "--rig", "/Hero/LeftEye", "--dry-run"]),
    "bake_dry_unknown_smile": ((H,), ["bake", H, "--smile", "grumpy", "--dry-run"]),
    "bake_dry_keypoints_rig": ((H,), ["bake", H, "--smile", "knowing", "--as", "keypoints", "--rig", "/Nope",
                                      "--dry-run", "--json"]),
    "bake_dry_out_self": ((H,), ["bake", H, "--smile", "knowing", "-o", H, "--dry-run"]),
    "inspect_rig_missing": ((H,), ["inspect", H, "--rig", "/Hero/Nope", "-o", "o.png"]),
    "inspect_compare_rig_alone": ((H,), ["inspect", H, "--compare-rig", "/Hero/SmileRig", "-o", "o.png"]),
    "inspect_compare_rig_missing": ((H, V), ["inspect", H, "--compare", V, "--compare-rig", "/Nope", "-o", "o.png"]),
    "author_rig_property": ((V,), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468",
                                   "--rig", "/Villain/SmileRig.x", "--dry-run"]),
    "validate_json_junit_stdout": ((H,), ["validate", H, "--json", "--junit", "-"]),
    "validate_rig_flag": ((H,), ["validate", H, "--rig", "/Hero/SmileRig"]),
    "catalogue_json_unknown": ((), ["catalogue", "grumpy", "--json"]),
    "schema_path_json_extra": ((), ["schema-path", "--json", "extra"]),
})


def flag_cases() -> list[Case]:
    return [(f"flags-{name}", _with(*files, argv=argv)) for name, (files, argv) in FLAG_CASES.items()]


def _fifo(folder: Path, name: str) -> str:
    import os

    os.mkfifo(folder / name)
    return name


def _sublayering(folder: Path, name: str, target: str) -> str:
    (folder / name).write_text(f"#usda 1.0\n(\n    subLayers = [@./{target}@]\n)\n")
    return name


# file safety (issue 11's other half): a command must never block, overwrite an input, or remove a mesh
SAFETY: dict[str, Callable[[Path], list[str]]] = {
    "fifo_asset": lambda d: ["validate", _fifo(d, "p.usda")],
    "fifo_transfer": lambda d: (_copy(d, H), ["transfer", H, _fifo(d, "p.usda"), "--smile", "knowing", "-o", "o.usda"])[1],
    "fifo_sublayer_validate": lambda d: (_fifo(d, "p.usda"), ["validate", _sublayering(d, "s.usda", "p.usda")])[1],
    "fifo_sublayer_transfer": lambda d: (_copy(d, H), _fifo(d, "p.usda"),
                                         ["transfer", H, _sublayering(d, "s.usda", "p.usda"), "--smile", "knowing",
                                          "-o", "o.usda"])[-1],
    "fifo_keypoints": lambda d: (_copy(d, V), ["author", V, "--mesh", "/Villain/Face", "--keypoints",
                                               _fifo(d, "k.json"), "-o", "o.usda"])[1],
    "dev_zero_keypoints": lambda d: (_copy(d, V), ["author", V, "--mesh", "/Villain/Face", "--keypoints",
                                                   "/dev/zero", "-o", "o.usda"])[1],
    "transfer_out_is_src": lambda d: (_copy(d, H, V), ["transfer", H, V, "--smile", "knowing", "-o", H])[1],
    "measure_out_is_neutral": lambda d: (_copy(d, H, V), ["measure", H, V, "--smile", "warm", "--into", V,
                                                          "-o", H])[1],
    "junit_over_asset": lambda d: (_copy(d, V), ["validate", V, "--junit", V])[1],
    "rig_on_mesh": lambda d: (_copy(d, V), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468",
                                            "--rig", "/Villain/Face"])[1],
    "rig_on_root": lambda d: (_copy(d, V), ["author", V, "--mesh", "/Villain/Face", "--profile", "mediapipe468",
                                            "--rig", "/Villain"])[1],
    "bake_out_is_face": lambda d: (_copy(d, H), ["bake", H, "--smile", "knowing", "-o", f"./{H}"])[1],
}


def _shot(folder: Path, name: str = "shot.usda", instanceable: bool = False) -> str:
    """A shot: /World with /World/Hero and /World/Villain referenced, kind=component models."""
    _copy(folder, H, V)
    flag = "        instanceable = true\n" if instanceable else ""
    chars = "".join(f'    def "{c}" (\n{flag}        prepend references = @./{a}@\n        kind = "component"\n'
                    f"    )\n    {{\n    }}\n" for c, a in (("Hero", H), ("Villain", V)))
    (folder / name).write_text('#usda 1.0\n(\n    defaultPrim = "World"\n    metersPerUnit = 0.01\n'
                               '    upAxis = "Y"\n)\n\ndef Xform "World" (\n    kind = "assembly"\n)\n{\n'
                               + chars + "}\n")
    return name


def _package(folder: Path) -> str:
    import zipfile

    _copy(folder, H)
    with zipfile.ZipFile(folder / "pkg.usdz", "w", zipfile.ZIP_STORED) as z:
        z.write(folder / H, H)
    return "pkg.usdz"


# several characters, instanced characters, packages and resolver identifiers (issue 11's composition)
COMPOSITION: dict[str, Callable[[Path], list[str]]] = {
    "shot_transfer_into": lambda d: ["transfer", H, _shot(d), "--smile", "knowing", "-o", "o.usda"],
    "shot_transfer_into_place": lambda d: ["transfer", H, _shot(d), "--smile", "knowing"],
    "shot_transfer_from": lambda d: ["transfer", _shot(d), V, "--smile", "knowing", "--dry-run"],
    "shot_transfer_self": lambda d: ["transfer", _shot(d), "shot.usda", "--smile", "knowing"],
    "shot_transfer_one_flag": lambda d: ["transfer", _shot(d), "shot.usda", "--smile", "knowing",
                                         "--dst-rig", "/World/Villain"],
    "shot_transfer_world": lambda d: ["transfer", H, _shot(d), "--smile", "knowing", "--dst-rig", "/World"],
    "shot_measure_into": lambda d: (_copy(d, "paper_table4.csv"),
                                    ["measure", "paper_table4.csv", "--smile", "warm", "--into", _shot(d)])[1],
    "shot_measure_poses": lambda d: ["measure", _shot(d), "shot.usda", "--smile", "warm", "--into", V,
                                     "-o", "o.usda"],
    "shot_bake": lambda d: ["bake", _shot(d), "--smile", "knowing"],
    "shot_bake_dry": lambda d: ["bake", _shot(d), "--smile", "knowing", "--dry-run", "--json"],
    "shot_bake_keypoints": lambda d: ["bake", _shot(d), "--smile", "knowing", "--as", "keypoints"],
    "shot_bake_villain": lambda d: ["bake", _shot(d), "--smile", "knowing", "--rig", "/World/Villain"],
    "shot_inspect": lambda d: ["inspect", _shot(d), "-o", "o.png"],
    "shot_inspect_compare": lambda d: ["inspect", H, "--compare", _shot(d), "-o", "o.png"],
    "instanced_transfer_into": lambda d: ["transfer", H, _shot(d, instanceable=True), "--smile", "knowing",
                                          "--dst-rig", "/World/Villain"],
    "instanced_transfer_out": lambda d: ["transfer", H, _shot(d, instanceable=True), "--smile", "knowing",
                                         "--dst-rig", "/World/Hero", "-o", "o.usda"],
    "instanced_measure": lambda d: (_copy(d, "paper_table4.csv"),
                                    ["measure", "paper_table4.csv", "--smile", "warm", "--into",
                                     _shot(d, instanceable=True), "--rig", "/World/Hero", "--dry-run"])[1],
    "instanced_bake": lambda d: ["bake", _shot(d, instanceable=True), "--smile", "knowing", "--rig", "/World/Hero"],
    "instanced_author": lambda d: ["author", _shot(d, instanceable=True), "--mesh", "/World/Villain/Face",
                                   "--profile", "mediapipe468", "--rig", "/World/VillainRig"],
    "instanced_author_replace": lambda d: ["author", _shot(d, instanceable=True), "--mesh", "/World/Hero/Face",
                                           "--profile", "mediapipe468", "--rig", "/World/Hero/SmileRig"],
    "instanced_validate": lambda d: ["validate", _shot(d, instanceable=True)],
    "usdz_transfer_in_place": lambda d: ["transfer", H, _package(d), "--smile", "knowing"],
    "usdz_transfer_member_in_place": lambda d: (_package(d), ["transfer", H, "pkg.usdz[hero.usda]", "--smile",
                                                              "knowing"])[1],
    "usdz_measure_in_place": lambda d: (_copy(d, "paper_table4.csv"),
                                        ["measure", "paper_table4.csv", "--smile", "warm", "--into", _package(d)])[1],
    "usdz_author_in_place": lambda d: ["author", _package(d), "--mesh", "/Hero/Face", "--profile", "mediapipe468",
                                       "--rig", "/Hero/Rig2", "--dry-run"],
    "usdz_member_missing": lambda d: (_package(d), ["validate", "pkg.usdz[nothing.usda]"])[1],
    "usdz_member_missing_transfer": lambda d: (_package(d), ["transfer", H, "pkg.usdz[nothing.usda]", "--smile",
                                                             "knowing", "-o", "o.usda"])[1],
    "usdz_fifo_member": lambda d: ["validate", f"{_fifo(d, 'p.usdz')}[hero.usda]"],
    "usdz_fifo_bake": lambda d: ["bake", f"{_fifo(d, 'p.usdz')}[hero.usda]", "--smile", "knowing", "-o", "o.usda"],
    "usdz_fifo_sublayer": lambda d: (_fifo(d, "p.usdz"), ["validate", _sublayering(d, "s.usda", "p.usdz[hero.usda]")])[1],
    "identifier_unknown": lambda d: (_copy(d, H), ["transfer", H, "studio:/assets/villain", "--smile", "knowing",
                                                   "-o", "o.usda"])[1],
    "identifier_unknown_validate": lambda d: ["validate", "studio:/assets/villain"],
    "identifier_anon": lambda d: ["validate", "anon:0x1234:face.usda"],
}


def composition_cases() -> list[Case]:
    return [(f"compose-{name}", setup) for name, setup in COMPOSITION.items()]


def safety_cases() -> list[Case]:
    return [(f"safety-{name}", setup) for name, setup in SAFETY.items()]


def all_cases() -> list[Case]:
    return asset_cases() + keypoint_cases() + flag_cases() + safety_cases() + composition_cases()
