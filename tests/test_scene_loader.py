"""Crafted scene files: each is refused with the file and the line or field named, no traceback.

The loader runs in a subprocess (``shearcell validate``) under a memory limit and a generous
timeout, so that a hang or a memory blow-up fails the test instead of hanging the suite. These
are not speed tests."""
import resource
import subprocess

import pytest
import yaml

from conftest import scene_dict

MEMORY = 2 << 30      # bytes of address space for the subprocess
TIMEOUT = 120         # seconds; a hang fails, a slow machine passes


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def validate(path):
    try:
        r = subprocess.run(["shearcell", "validate", str(path)], capture_output=True, text=True,
                           timeout=TIMEOUT, preexec_fn=_limit)
    except subprocess.TimeoutExpired:
        pytest.fail(f"shearcell validate {path} did not finish within {TIMEOUT} s")
    return r


BASE = yaml.safe_dump(scene_dict(), sort_keys=False)


def bomb(levels, width, field="observables"):
    """Each level an anchored list of ``width`` aliases of the level below: width**levels values."""
    out = ["a0: &a0 [" + ", ".join(["rheology"] * width) + "]"]
    for i in range(1, levels + 1):
        out.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return BASE.replace(f"{field}: []", "\n".join(out) + f"\n{field}: *a{levels}")


CASES = {
    # name: (file bytes, expected message after "shearcell: error: <path>")
    "alias_bomb": (bomb(9, 10), r": line \d+: more than 64 aliases \(\*name\)"),
    "alias_bomb_few_aliases": (bomb(6, 10), r": line \d+: aliases expand this to more than 200000 values"),
    "huge": (BASE + "# " + "x" * (50 << 20) + "\n", r": \d+ bytes, larger than 256 KiB; a scene or config is a short text file"),
    "deep": (BASE + "extra: " + "[" * 50000 + "]" * 50000 + "\n", r": line \d+: nested more than 32 levels deep"),
    "latin1": (BASE.replace("seed: 7", "seed: 7  # caf\xe9").encode("latin-1"),
               r": line \d+: byte b'\\xe9' is not UTF-8 \(scenes and configs are UTF-8 text\)"),
    "nan": (BASE.replace("kappa: 10000.0", "kappa: .nan"), r": field 'contact.kappa': nan is not a finite number"),
    "inf_in_list": (BASE.replace("strain:\n", "strain:\n  sampling: -.inf\n").replace("  sampling: 0.5\n", ""),
                    r": field 'strain.sampling': -inf is not a finite number"),
    "duplicate": (BASE + "N: 300\n", r": line \d+: not valid YAML \(duplicate key 'N' \(first at line \d+\); "
                                     r"give each field once\)"),
    "duplicate_nested": (BASE.replace("  e: 0.5\n", "  e: 0.5\n  e: 0.9\n"),
                         r": line \d+: not valid YAML \(duplicate key 'e' \(first at line \d+\)"),
    "name_newline": ('name: "demo\\n"\n' + BASE, r": field 'name': 'demo\\n' contains a line break or control "
                                                 r"character \(text fields are one line\)"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_crafted_scene_is_refused_with_file_and_place(tmp_path, case):
    content, expected = CASES[case]
    path = tmp_path / f"{case}.yaml"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    r = validate(path)
    assert r.returncode == 1, r.stdout
    assert "Traceback" not in r.stderr
    import re
    assert re.match(rf"shearcell: error: {re.escape(str(path))}{expected}", r.stderr), r.stderr


def test_the_base_scene_and_a_merge_key_are_accepted(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(BASE)
    assert validate(path).returncode == 0
    # a merge key that overrides a merged field is not a duplicate
    text = BASE.replace("contact:\n", "defaults: &c {kappa: 1000.0, e: 0.5, mu_p: 0.5}\ncontact:\n  <<: *c\n")
    path.write_text(text)
    from shearcell.scene import load_yaml
    assert load_yaml(path)["contact"]["kappa"] == 10000.0
