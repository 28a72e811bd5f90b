// The study panel: when the server runs a user study (sketchpilot serve --study NAME),
// show the task, the clock and the targets reached, from GET /api/study (see
// studies/session.py for its fields). Without a study the route answers 404 and the
// panel never appears.

const POLL_MS = 500;

function formatClock(seconds) {
  const s = Math.max(0, Math.floor(seconds));
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, "0")}`;
}

function element(tag, className, text) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

export class StudyPanel {
  constructor(parent) {
    this.root = element("section", "study-panel");
    this.root.setAttribute("aria-label", "User study");
    this.root.hidden = true;
    this.title = element("h2", "study-title");
    this.clock = element("span", "study-clock", "0:00");
    const head = element("div", "study-head");
    head.append(this.title, this.clock);
    this.task = element("p", "study-task");
    this.targets = element("ol", "study-targets");
    this.outcome = element("p", "study-outcome");
    this.root.append(head, this.task, this.targets, this.outcome);
    parent.prepend(this.root);
  }

  // Draw one /api/study object.
  render(study) {
    this.root.hidden = false;
    this.title.textContent = study.title;
    this.task.textContent = study.description;
    const limit = formatClock(study.time_limit_s);
    this.clock.textContent = study.started
      ? `${formatClock(study.elapsed_s)} / ${limit}`
      : `${limit} (starts at take-off)`;
    this.clock.classList.toggle("study-late", study.elapsed_s > 0.8 * study.time_limit_s);
    this.targets.replaceChildren(
      ...study.targets.map((target) => {
        const done = target.reached_s !== null;
        const label = done ? `${target.name}: reached at ${target.reached_s.toFixed(1)} s` : target.name;
        const item = element("li", done ? "study-done" : target.name === study.current ? "study-now" : "", label);
        return item;
      }),
    );
    let outcome = "";
    if (study.end === "done") outcome = `Done in ${study.elapsed_s.toFixed(1)} s. Land when you are ready.`;
    else if (study.end === "time limit") outcome = "Time is up: please land.";
    else if (study.end === "crash") outcome = "The drone crashed: the run is over.";
    else if (study.end) outcome = `The run ended: ${study.end}.`;
    if (study.report) outcome += " The report is in the data folder.";
    else if (study.end && study.log) outcome += " The report is written once the drone has landed.";
    this.outcome.textContent = outcome;
  }
}

// Poll the server while the page is open; stop for good when there is no study.
export function watchStudy(panel, fetchImpl = fetch) {
  let stopped = false;
  async function poll() {
    if (stopped) return;
    try {
      const response = await fetchImpl("/api/study", { cache: "no-store" });
      if (response.status === 404) {
        stopped = true;
        return;
      }
      if (response.ok) panel.render(await response.json());
    } catch {
      // The server is restarting: try again at the next tick.
    }
    setTimeout(poll, POLL_MS);
  }
  poll();
  return () => {
    stopped = true;
  };
}

const layout = document.querySelector("main") || document.body;
watchStudy(new StudyPanel(layout));
