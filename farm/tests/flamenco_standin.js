// SPDX-License-Identifier: GPL-3.0-or-later
//
// A small stand-in for Flamenco 3's job-author API, enough to run a job type's compileJob under
// Node and record what it makes: author.Task / author.Command, task.addCommand / addDependency,
// job.addTask, the `path` helpers and `print`. Settings missing from the job get their JOB_TYPE
// default, as the manager does; a required setting still missing is an error.
//
//   node flamenco_standin.js JOB_TYPE.js SETTINGS.json     prints {"job_type": ..., "tasks": [...]}
//
// Exit status 1 with the thrown message on stderr when compileJob throws. SETTINGS.json may hold a
// list of settings objects: then each is compiled in a fresh context and a list is printed, with
// {"error": message} for those that throw.

"use strict";
const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

function compile(jobTypeFile, source, given) {
    const tasks = [];
    const log = [];
    const author = {
        Task(name, type) {
            const task = {
                name, type, commands: [], dependencies: [],
                addCommand(command) { this.commands.push(command); },
                addDependency(other) {
                    if (!other || typeof other.name !== "string") {
                        throw new Error(`addDependency: not a task: ${other}`);
                    }
                    this.dependencies.push(other);
                },
            };
            return task;
        },
        Command(type, parameters) {
            return { type, parameters };
        },
    };
    const path = {
        join: (...parts) => nodePath.posix.join(...parts),
        dirname: (p) => nodePath.posix.dirname(p),
        basename: (p) => nodePath.posix.basename(p),
        stem: (p) => nodePath.posix.parse(p).name,
    };
    const context = vm.createContext({ author, path, print: (...a) => log.push(a.join(" ")) });
    vm.runInContext(source + "\n;globalThis.JOB_TYPE = JOB_TYPE; globalThis.compileJob = compileJob;", context,
                    { filename: jobTypeFile });
    const jobType = context.JOB_TYPE;
    const settings = {};
    for (const s of jobType.settings) {
        if (s.key in given) {
            settings[s.key] = given[s.key];
        } else if ("default" in s) {
            settings[s.key] = s.default;
        } else if (s.required) {
            throw new Error(`the job has no value for the required setting ${s.key}`);
        }
    }
    const job = {
        name: "test job", created: new Date(0), settings,
        addTask(task) {
            if (tasks.indexOf(task) >= 0) {
                throw new Error(`task ${task.name} added twice`);
            }
            tasks.push(task);
        },
    };
    context.compileJob(job);
    for (const t of tasks) {
        for (const d of t.dependencies) {
            if (tasks.indexOf(d) < 0) {
                throw new Error(`task ${t.name} depends on ${d.name}, which is not in the job`);
            }
        }
    }
    return {
        job_type: jobType,
        log,
        tasks: tasks.map((t) => ({ name: t.name, type: t.type, commands: t.commands,
                                   dependencies: t.dependencies.map((d) => d.name) })),
    };
}

function main() {
    const [jobTypeFile, settingsFile] = process.argv.slice(2);
    const source = fs.readFileSync(jobTypeFile, "utf8");
    const given = JSON.parse(fs.readFileSync(settingsFile, "utf8"));
    let out;
    if (Array.isArray(given)) {
        out = given.map((g) => {
            try {
                return compile(jobTypeFile, source, g);
            } catch (e) {
                return { error: String(e) };
            }
        });
    } else {
        try {
            out = compile(jobTypeFile, source, given);
        } catch (e) {
            process.stderr.write(`compileJob: ${e}\n`);
            process.exit(1);
        }
    }
    process.stdout.write(JSON.stringify(out, null, 1) + "\n");
}

main();
