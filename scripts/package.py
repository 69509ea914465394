#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Builds the two installable packages of the add-on into dist/ (see docs/packaging.md).

    python3 scripts/package.py [--out DIR] [--extension-builder auto|chroot|blender|zip]

* ``dist/sketch_transfer-VERSION-addon.zip``: a legacy add-on for Blender 3.4 to 4.1 (Preferences >
  Add-ons > Install). One top folder, ``sketch_transfer/``, holding the package as it is in
  ``addon/`` with the compiled ``_sat.abi3.so``, without ``tests/`` and ``__pycache__``.
* ``dist/sketch_transfer-VERSION-extension.zip``: an extension for Blender 4.2 and newer (Get
  Extensions > Install from Disk, or ``blender --command extension install-file``): the same files at
  the zip's root, plus ``blender_manifest.toml``. Built by ``blender --command extension build``
  (a Blender >= 4.2: ``$SAT_PACKAGE_BLENDER``, else the Debian 13 chroot's 4.3 through
  scripts/chroot.sh when it exists and we are root), then checked with ``extension validate``.
  With no such Blender (or ``--extension-builder zip``) the zip is assembled here with the same
  layout, and the script says that it was not validated.

VERSION is bl_info["version"] of addon/sketch_transfer/__init__.py. The script does not build the
compiled module: run ``make build`` first. It refuses a module that needs more than libc/libm
(a module linked to the shared SuiteSparse loads only on Debian 12).
"""

import argparse
import ast
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PACKAGE = "sketch_transfer"
SOURCE = os.path.join(ROOT, "addon", PACKAGE)
MODULE = "_sat.abi3.so"
EXCLUDED_DIRS = {"tests", "__pycache__"}
EXCLUDED_SUFFIXES = (".pyc", ".pyo", ".orig", ".rej", "~")
ALLOWED_NEEDED = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "ld-linux-x86-64.so.2"}
ZIP_TIME = (2024, 1, 1, 0, 0, 0)  # fixed entry times: the same tree gives the same zip

MANIFEST = """\
schema_version = "1.0.0"

id = "{id}"
version = "{version}"
name = "{name}"
tagline = "{tagline}"
maintainer = "{maintainer}"
type = "add-on"
{website}tags = ["Animation"]

# Extensions exist from Blender 4.2 (the add-on zip serves 3.4-4.1); the compiled core is built for
# the CPython 3.10 limited API, so it loads in every official build's Python (3.10, 3.11, 3.13).
blender_version_min = "4.2.0"
license = ["SPDX:GPL-3.0-or-later"]

# The platform of the compiled core this package carries, read from its ELF header (glibc >= 2.35).
platforms = ["{platform}"]

[permissions]
files = "Read and write OBJ, PC2 and FBX files"

[build]
paths_exclude_pattern = ["__pycache__/", "*.pyc", "/tests/"]
"""


class PackageError(Exception):
    pass


def read_bl_info():
    """bl_info of the add-on, read without importing it."""
    path = os.path.join(SOURCE, "__init__.py")
    with open(path, encoding="utf-8") as f:
        tree = ast.parse(f.read(), path)
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "bl_info" for t in node.targets):
            return ast.literal_eval(node.value)
    raise PackageError(f"{path}: no bl_info dictionary")


def version_string(bl_info):
    v = bl_info.get("version")
    if not (isinstance(v, tuple) and len(v) == 3 and all(isinstance(x, int) and x >= 0 for x in v)):
        raise PackageError(f"bl_info['version'] must be three non-negative integers, got {v!r}")
    return "%d.%d.%d" % v


# ELF e_machine -> Blender's platform name (Linux only: the module is built as an ELF shared object).
ELF_PLATFORMS = {0x3E: "linux-x64", 0xB7: "linux-arm64"}


def module_platform(path):
    """Blender's platform name for the ELF binary at ``path`` (what the manifest declares)."""
    with open(path, "rb") as f:
        head = f.read(20)
    if len(head) < 20 or head[:4] != b"\x7fELF":
        raise PackageError(f"{path} is not an ELF shared object: cannot tell its platform")
    machine = int.from_bytes(head[18:20], "little" if head[5] == 1 else "big")
    if machine not in ELF_PLATFORMS:
        raise PackageError(f"{path} is built for ELF machine {machine:#x}, which no Blender platform name "
                           f"covers here ({', '.join(sorted(ELF_PLATFORMS.values()))})")
    return ELF_PLATFORMS[machine]


def check_module():
    path = os.path.join(SOURCE, MODULE)
    if not os.path.isfile(path):
        raise PackageError(f"{path} is missing: run `make build` first")
    module_platform(path)
    readelf = shutil.which("readelf")
    if readelf is None:
        print("package.py: readelf not found, not checking what the compiled module links to", file=sys.stderr)
        return path
    out = subprocess.run([readelf, "-d", path], stdout=subprocess.PIPE, text=True, check=True).stdout
    needed = [line.split("[", 1)[1].rstrip("]").strip() for line in out.splitlines() if "(NEEDED)" in line]
    extra = [n for n in needed if n not in ALLOWED_NEEDED]
    if extra:
        raise PackageError(f"{path} needs {', '.join(extra)}: a package must carry the self-contained build "
                           "(SuiteSparse, LAPACK and BLAS linked in), which needs only libc and libm")
    return path


def package_files():
    """(path on disk, path inside the package) of every file that ships, sorted."""
    files = []
    for dirpath, dirnames, filenames in os.walk(SOURCE):
        dirnames[:] = sorted(d for d in dirnames if d not in EXCLUDED_DIRS and not d.startswith("."))
        for name in sorted(filenames):
            if name.startswith(".") or name.endswith(EXCLUDED_SUFFIXES):
                continue
            full = os.path.join(dirpath, name)
            files.append((full, os.path.relpath(full, SOURCE).replace(os.sep, "/")))
    return files


def write_zip(path, entries):
    """entries: (path on disk or None, name in the zip, bytes when the path is None)."""
    tmp = path + ".part"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for full, name, data in entries:
            info = zipfile.ZipInfo(name, ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            executable = full is not None and os.access(full, os.X_OK)
            info.external_attr = ((0o755 if executable else 0o644) | 0o100000) << 16
            if data is None:
                with open(full, "rb") as f:
                    data = f.read()
            z.writestr(info, data)
    os.replace(tmp, path)


def build_addon_zip(out_dir, version, files):
    path = os.path.join(out_dir, f"{PACKAGE}-{version}-addon.zip")
    write_zip(path, [(full, f"{PACKAGE}/{rel}", None) for full, rel in files])
    return path


def manifest_text(bl_info, version, platform=None):
    def clean(s):
        return str(s).replace("\\", "\\\\").replace('"', '\\"')
    tagline = bl_info.get("description", "")
    if len(tagline) > 64:
        tagline = "Transfer animation to a new character along drawn stroke pairs"
    if platform is None:
        platform = module_platform(os.path.join(SOURCE, MODULE))
    return MANIFEST.format(id=PACKAGE, version=version, platform=platform, name=clean(bl_info["name"]),
                           tagline=clean(tagline),
                           maintainer=clean(bl_info.get("author", "")), website=(f'website = "{clean(bl_info["doc_url"])}"\n' if bl_info.get("doc_url") else ""))


def chroot_root(name):
    parent = os.environ.get("SAT_CHROOT_DIR") or "/var/cache/sketch-transfer/chroots"
    return os.path.join(parent, name)


def extension_builder(choice):
    """(kind, command prefix, directory the builder sees as /) or None for the zip fallback."""
    if choice == "zip":
        return None
    env = os.environ.get("SAT_PACKAGE_BLENDER")
    if choice in ("auto", "blender") and env:
        return "blender", shlex.split(env), "/"
    if choice == "blender":
        raise PackageError("--extension-builder blender needs SAT_PACKAGE_BLENDER (a Blender >= 4.2)")
    root = chroot_root("trixie")
    usable = (os.geteuid() == 0 and os.path.exists(os.path.join(root, ".sat-chroot-complete")))
    if usable:
        return "chroot", [os.path.join(HERE, "chroot.sh"), "trixie", "run", "/usr/bin/blender"], root
    if choice == "chroot":
        raise PackageError(f"the trixie chroot ({root}) is not there or we are not root: make it with "
                           "`scripts/chroot.sh trixie` (as root)")
    return None


def run_blender(cmd, what):
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace",
                          timeout=600)
    # Its exit status says whether it worked; "FATAL_ERROR" lines are its own failure reports. Other
    # lines with "Error" can be start-up noise (Debian's 5.2 prints a ModuleNotFoundError for cattrs).
    if proc.returncode != 0 or any(ln.startswith("FATAL_ERROR") for ln in proc.stdout.splitlines()):
        raise PackageError(f"{what} failed (exit {proc.returncode}):\n{proc.stdout.strip()}")
    return proc.stdout


def build_extension(out_dir, bl_info, version, files, choice):
    path = os.path.join(out_dir, f"{PACKAGE}-{version}-extension.zip")
    manifest = manifest_text(bl_info, version).encode("utf-8")
    builder = extension_builder(choice)
    if builder is None:
        write_zip(path, [(None, "blender_manifest.toml", manifest)] + [(full, rel, None) for full, rel in files])
        return path, "assembled by package.py (no Blender >= 4.2 to build or validate it)"
    kind, cmd, root = builder
    scratch_parent = os.path.join(root, "tmp")
    work = tempfile.mkdtemp(prefix="sat-package-", dir=scratch_parent)
    try:
        src = os.path.join(work, "src")
        os.makedirs(os.path.join(work, "out"))
        for full, rel in files:
            dest = os.path.join(src, rel)
            os.makedirs(os.path.dirname(dest), exist_ok=True)
            shutil.copy2(full, dest)
        with open(os.path.join(src, "blender_manifest.toml"), "wb") as f:
            f.write(manifest)
        inside = "/" + os.path.relpath(work, root)  # the same folder as the builder sees it
        built_inside = f"{inside}/out/{os.path.basename(path)}"
        run_blender(cmd + ["--command", "extension", "build", "--source-dir", f"{inside}/src",
                           "--output-filepath", built_inside], "blender --command extension build")
        run_blender(cmd + ["--command", "extension", "validate", built_inside],
                    "blender --command extension validate")
        shutil.copyfile(os.path.join(work, "out", os.path.basename(path)), path + ".part")
        os.replace(path + ".part", path)
        version_line = run_blender(cmd + ["-b", "--factory-startup", "--version"], "blender --version")
        blender = next((ln.strip() for ln in version_line.splitlines() if ln.startswith("Blender ")), "Blender")
        where = " in the Debian 13 chroot" if kind == "chroot" else ""
        return path, f"built and validated by {blender}{where}"
    finally:
        shutil.rmtree(work, ignore_errors=True)


def check_layout(path, prefix, manifest):
    """The zip holds __init__.py and the module under prefix, and nothing from tests/ or caches."""
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        bad = z.testzip()
    if bad is not None:
        raise PackageError(f"{path}: entry {bad} is corrupt")
    for required in ("__init__.py", MODULE) + (("blender_manifest.toml",) if manifest else ()):
        if prefix + required not in names:
            raise PackageError(f"{path}: {prefix + required} is missing")
    for n in names:
        parts = n.split("/")
        if not n.startswith(prefix) or "tests" in parts[:-1] or "__pycache__" in parts or n.endswith(".pyc"):
            raise PackageError(f"{path}: unexpected entry {n}")


def main(argv):
    p = argparse.ArgumentParser(prog="scripts/package.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=os.path.join(ROOT, "dist"), help="output folder (default: dist/)")
    p.add_argument("--extension-builder", choices=("auto", "chroot", "blender", "zip"), default="auto",
                   help="who builds the extension: the trixie chroot's Blender 4.3, $SAT_PACKAGE_BLENDER, "
                        "or package.py itself (default: the first of those that is usable)")
    args = p.parse_args(argv)
    try:
        bl_info = read_bl_info()
        version = version_string(bl_info)
        check_module()
        files = package_files()
        os.makedirs(args.out, exist_ok=True)
        addon = build_addon_zip(args.out, version, files)
        check_layout(addon, PACKAGE + "/", manifest=False)
        extension, how = build_extension(args.out, bl_info, version, files, args.extension_builder)
        check_layout(extension, "", manifest=True)
    except (PackageError, OSError, subprocess.SubprocessError) as e:
        print(f"package.py: error: {e}", file=sys.stderr)
        return 1
    print(f"{os.path.relpath(addon, ROOT)}: add-on for Blender 3.4 to 4.1 ({len(files)} files)")
    print(f"{os.path.relpath(extension, ROOT)}: extension for Blender 4.2 and newer, {how}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
