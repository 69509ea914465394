// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type: a Sketch Transfer bake in pieces (docs/farm.md).
//
// One task per chunk of output frames runs
//   blender -b SHOT.blend --python-exit-code 1 --python .../bake.py -- EXTRA --range A:B --piece PIECE.pc2
// and a final task, after all of them, runs
//   blender -b SHOT.blend --python-exit-code 1 --python .../bake.py -- EXTRA --merge PIECE.pc2... --mode M (--save | --output FILE)
// which writes the shot's shape keys and action, or one PC2, identical to one bake.
//
// Install: copy this file into the Flamenco Manager's `scripts/` folder (next to the manager
// executable) and restart the manager; the job type appears as "Sketch Transfer Bake".

// The add-on's own module, found from the scene's settings class (works whether the add-on is
// installed as `sketch_transfer` or as an extension `bl_ext.REPO.sketch_transfer`).
const ADDON_MODULE = "__import__('importlib').import_module("
    + "type(C.scene.sketch_transfer).__module__.rsplit('.', 1)[0]";

const JOB_TYPE = {
    label: "Sketch Transfer Bake",
    description: "Bake Sketch Transfer in pieces of output frames, then merge them into one bake",
    settings: [
        { key: "blender_cmd", type: "string", default: "{blender}", visible: "hidden" },
        { key: "blendfile", type: "string", subtype: "file_path", required: true, eval: "bpy.data.filepath",
          description: "The .blend file with the Sketch Transfer settings", visible: "web" },
        { key: "bake_script", type: "string", subtype: "file_path", required: true,
          eval: "__import__('os').path.join(__import__('os').path.dirname(" + ADDON_MODULE + ").__file__), "
              + "'scripts', 'bake.py')",
          description: "addon/sketch_transfer/scripts/bake.py as the workers see it" },
        { key: "output_frames", type: "int32", required: true,
          eval: ADDON_MODULE + " + '.bridge').output_frame_count(C.scene)",
          description: "Output frames of one bake (key frames and in-betweens); the pieces split these" },
        { key: "chunks", type: "int32", default: 4, required: true, propargs: { min: 1 },
          description: "Number of pieces" },
        { key: "piece_dir", type: "string", subtype: "dir_path", required: true,
          description: "Shared folder for the pieces (PC2 files and their .json)" },
        { key: "mode", type: "string", required: true, default: "relative", choices: ["relative", "absolute", "cache"],
          description: "How the merge stores the bake" },
        { key: "cache", type: "string", subtype: "file_path", default: "",
          description: "The PC2 file of the merged bake (mode cache; empty: the panel's)" },
        { key: "output_blend", type: "string", subtype: "file_path", default: "",
          description: "Where the merge saves the result (empty: the .blend itself)" },
        { key: "extra_args", type: "string", default: "",
          description: "bake.py options given to every step, e.g. --frames 1:240 --step 2 (separated by spaces)" },
    ],
};

// count contiguous ranges of near-equal length covering 0 .. total-1 (sketch_transfer.farm.chunks)
function chunkRanges(total, count) {
    count = Math.max(1, Math.min(count, total));
    const bounds = [];
    for (let i = 0; i <= count; i++) {
        bounds.push(Math.floor(i * total / count));
    }
    const out = [];
    for (let i = 0; i < count; i++) {
        out.push([bounds[i], bounds[i + 1]]);
    }
    return out;
}

function pad5(n) {
    return String(n).padStart(5, "0");
}

function bakeCommand(settings, args) {
    return author.Command("blender-render", {
        exe: settings.blender_cmd,
        exeArgs: "{blenderArgs}",
        argsBefore: [],
        blendfile: settings.blendfile,
        args: ["--python-exit-code", "1", "--python", settings.bake_script, "--"].concat(args),
    });
}

function compileJob(job) {
    const settings = job.settings;
    const total = settings.output_frames;
    const count = settings.chunks;
    if (!Number.isInteger(total) || total < 1) {
        throw `output_frames must be a whole number of at least 1, got ${total}`;
    }
    if (!Number.isInteger(count) || count < 1) {
        throw `chunks must be a whole number of at least 1, got ${count}`;
    }
    if (["relative", "absolute", "cache"].indexOf(settings.mode) < 0) {
        throw `mode must be relative, absolute or cache, got ${settings.mode}`;
    }
    const extra = (settings.extra_args || "").split(/\s+/).filter((a) => a.length > 0);
    const pieces = [];
    const tasks = [];
    for (const [a, b] of chunkRanges(total, count)) {
        const piece = path.join(settings.piece_dir, `piece_${pad5(a)}-${pad5(b)}.pc2`);
        const task = author.Task(`bake-${a}-${b}`, "blender");
        task.addCommand(bakeCommand(settings, extra.concat(["--range", `${a}:${b}`, "--piece", piece])));
        pieces.push(piece);
        tasks.push(task);
        job.addTask(task);
    }
    const merge = author.Task("merge", "blender");
    let args = extra.concat(["--merge"], pieces, ["--mode", settings.mode]);
    if (settings.mode === "cache" && settings.cache) {
        args = args.concat(["--cache", settings.cache]);
    }
    args = args.concat(settings.output_blend ? ["--output", settings.output_blend] : ["--save"]);
    merge.addCommand(bakeCommand(settings, args));
    for (const task of tasks) {
        merge.addDependency(task);
    }
    job.addTask(merge);
    print(`Sketch Transfer: ${tasks.length} pieces of ${total} output frames and a merge`);
}
