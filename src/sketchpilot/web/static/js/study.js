// The study panel: when the server runs a user study (sketchpilot serve --study NAME),
// show the task, the clock and the targets reached, from GET /api/study (see
// studies/session.py and studies/desk.py for its fields). Without a study the route
// answers 404 and the panel never appears.
//
// The desk (studies/desk.py): the researcher seats a participant (their ID; the
// condition comes from the counterbalanced order unless chosen), the training time
// counts down, "Start the trial" starts the judged run, and after it the participant
// rates the difficulty (1-7, and optionally the raw NASA-TLX). In the joystick
// condition the pads give way to twin sticks (js/sticks.js) and the camera view takes
// no selection; a condition without the selection also leaves the camera view alone.

import { messages } from "./socket.js";
import { TwinSticks } from "./sticks.js";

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

async function post(path, body) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body),
  });
  const data = await response.json().catch(() => ({}));
  if (!response.ok) throw new Error(data.error || `the server answered ${response.status}`);
  return data;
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
    this.desk = element("div", "study-desk");
    this.error = element("p", "study-error");
    this.error.setAttribute("role", "alert");
    this.root.append(head, this.task, this.targets, this.outcome, this.desk, this.error);
    parent.prepend(this.root);
    this.deskKey = null;
    this.sticks = null;
  }

  // The desk's part of the panel, rebuilt only when its phase changes (the researcher's
  // typing survives the polls); the training clock is updated in place.
  renderDesk(desk) {
    if (!desk) return;
    const condition = desk.condition;
    const key = `${desk.phase}|${desk.participant}|${condition?.name}`;
    const flying = condition && (desk.phase === "training" || desk.phase === "trial");
    document.body.classList.toggle("study-joystick", !!flying && condition.interface === "joystick");
    document.body.classList.toggle("study-noselect", !!flying && !condition.selection);
    this.showSticks(!!flying && condition.interface === "joystick");
    if (key !== this.deskKey) {
      this.deskKey = key;
      this.error.textContent = "";
      this.desk.replaceChildren(...this.deskParts(desk));
    }
    const left = this.desk.querySelector(".study-training-left");
    if (left && desk.training_left_s !== null) {
      left.textContent = desk.training_left_s > 0
        ? `${formatClock(desk.training_left_s)} of practice left`
        : "Practice time is over";
    }
  }

  showSticks(on) {
    if (on && !this.sticks) {
      const controls = document.querySelector(".controls") || document.body;
      const send = (message) => window.sketchpilot?.link?.send(message);
      this.sticks = new TwinSticks(controls, send, messages.stick);
    }
    if (this.sticks) this.sticks.show(on);
  }

  act(path, body) {
    this.error.textContent = "";
    post(path, body).then(
      (study) => this.render(study),
      (error) => { this.error.textContent = error.message; },
    );
  }

  deskParts(desk) {
    const who = desk.participant ? `Participant ${desk.participant}` : "";
    const condition = desk.condition;
    const which = condition ? `${condition.title} (condition ${desk.position} of ${desk.conditions.length})` : "";
    if (desk.phase === "anonymous" || desk.phase === "done") {
      const form = element("form", "study-seat");
      const note = desk.phase === "done" ? `${who} has flown every condition. ` : "";
      form.append(element("p", "", `${note}Seat a participant (${desk.participants} so far):`));
      const id = element("input");
      Object.assign(id, { name: "participant", required: true, maxLength: 32, placeholder: "ID, e.g. P07" });
      id.setAttribute("aria-label", "Participant ID");
      const choice = element("select");
      choice.setAttribute("aria-label", "Condition");
      choice.append(new Option("next in the counterbalanced order", ""));
      for (const c of desk.conditions) choice.append(new Option(c.title, c.name));
      const go = element("button", "btn", "Seat participant");
      go.type = "submit";
      form.append(id, choice, go);
      form.addEventListener("submit", (e) => {
        e.preventDefault();
        this.act("/api/study/participant", { participant: id.value.trim(), condition: choice.value || null });
      });
      return [form];
    }
    if (desk.phase === "training") {
      const start = element("button", "btn btn-go-color study-start", "Start the trial");
      start.type = "button";
      start.addEventListener("click", () => this.act("/api/study/trial", {}));
      return [
        element("p", "study-phase", `${who}: training, ${which}.`),
        element("p", "", condition.instructions),
        element("p", "study-training-left", ""),
        element("p", "", "Land when the practice is over; the trial starts from the pad."),
        start,
      ];
    }
    if (desk.phase === "trial") return [element("p", "study-phase", `${who}: trial, ${which}.`)];
    return [this.ratingForm(desk, who, which)];
  }

  ratingForm(desk, who, which) {
    const form = element("form", "study-rating");
    form.append(element("p", "study-phase", `${who}: ${which} is done. How difficult was it to control the drone?`));
    const scale = element("div", "study-scale");
    scale.setAttribute("role", "radiogroup");
    for (let i = 1; i <= 7; i += 1) {
      const label = element("label", "study-point");
      const radio = element("input");
      Object.assign(radio, { type: "radio", name: "difficulty", value: String(i), required: true });
      label.append(radio, document.createTextNode(String(i)));
      scale.append(label);
    }
    form.append(scale, element("p", "study-hint", "1 = easiest to use, 7 = most difficult"));
    const tlx = element("details", "study-tlx");
    tlx.append(element("summary", "", "NASA-TLX (optional)"));
    const ask = element("label", "");
    const asked = element("input");
    asked.type = "checkbox";
    ask.append(asked, document.createTextNode(" Record the NASA-TLX ratings"));
    tlx.append(ask);
    const sliders = {};
    for (const scaleName of desk.tlx_scales) {
      const label = element("label", "study-tlx-scale", `${scaleName} `);
      const range = element("input");
      Object.assign(range, { type: "range", min: "0", max: "100", step: "5", value: "50", name: scaleName });
      label.append(range);
      tlx.append(label);
      sliders[scaleName] = range;
    }
    const save = element("button", "btn", "Save the ratings");
    save.type = "submit";
    form.append(tlx, save);
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      const picked = form.querySelector("input[name=difficulty]:checked");
      if (!picked) return;
      const scores = asked.checked
        ? Object.fromEntries(Object.entries(sliders).map(([k, v]) => [k, Number(v.value)]))
        : null;
      this.act("/api/study/rating", { difficulty: Number(picked.value), tlx: scores });
    });
    return form;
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
    this.renderDesk(study.desk);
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
