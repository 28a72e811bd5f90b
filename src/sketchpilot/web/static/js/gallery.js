// The photos of the collection being made (or the last one), newest first, and its
// 3D model: "Build 3D model" starts a reconstruction on the server and follows it.

const SHOWN = 24;
const MIN_REFRESH_MS = 2000;
const BUILD_POLL_MS = 1000;
const STAGES = {
  check: "checking the photos",
  extract: "finding features",
  match: "matching photos",
  verify: "checking pairs against the flight",
  map: "placing photos",
  align: "scaling to metres",
  export: "writing the model",
};

export class Gallery {
  constructor(section) {
    this.section = section;
    this.grid = section.querySelector("#gallery-grid");
    this.title = section.querySelector("#gallery-name");
    this.zip = section.querySelector("#gallery-zip");
    this.build = section.querySelector("#gallery-build");
    this.buildStatus = section.querySelector("#gallery-build-status");
    this.modelZip = section.querySelector("#gallery-model-zip");
    this.preview = section.querySelector("#gallery-model-preview");
    this.name = null;
    this.polling = null;
    if (this.build) this.build.addEventListener("click", () => this.startBuild());
    this.shownKey = null;
    this.lastFetchMs = 0;
    this.pending = null;
  }

  // Called with every state message; fetches only when the photo count changed.
  update(state) {
    const collection = state.collection;
    if (!collection || !collection.directory) return;
    const name = collection.directory.split(/[\\/]/).filter(Boolean).pop();
    const key = `${name}:${collection.images_kept}`;
    if (key === this.shownKey || collection.images_kept === 0) return;
    const wait = this.lastFetchMs + MIN_REFRESH_MS - performance.now();
    clearTimeout(this.pending);
    this.pending = setTimeout(() => this.load(name, key), Math.max(0, wait));
  }

  async load(name, key) {
    this.lastFetchMs = performance.now();
    let data;
    try {
      const response = await fetch(`api/collections/${encodeURIComponent(name)}?limit=${SHOWN}`, {
        cache: "no-store",
      });
      if (!response.ok) return;
      data = await response.json();
    } catch {
      return;
    }
    this.shownKey = key;
    if (this.name !== data.name) {
      this.name = data.name;
      this.pollBuild();
    }
    this.title.textContent = `${data.name} · ${data.images} kept`;
    if (this.zip) {
      this.zip.href = `api/collections/${encodeURIComponent(data.name)}/zip`;
      this.zip.hidden = false;
    }
    this.grid.replaceChildren(
      ...data.samples.map((sample) => {
        const link = document.createElement("a");
        link.href = sample.image;
        link.target = "_blank";
        link.rel = "noopener";
        link.title = `${sample.label} #${sample.index} · PSR ${sample.psr.toFixed(1)}`;
        const img = document.createElement("img");
        img.src = sample.image;
        img.alt = `${sample.label}, photo ${sample.index}`;
        img.loading = "lazy";
        // The photo at its own aspect ratio, with its box drawn over it in percentages.
        link.style.aspectRatio = `${sample.width_px} / ${sample.height_px}`;
        const [x, y, w, h] = sample.box_px;
        const box = document.createElement("i");
        box.className = "gallery-box";
        box.style.left = `${(100 * x) / sample.width_px}%`;
        box.style.top = `${(100 * y) / sample.height_px}%`;
        box.style.width = `${(100 * w) / sample.width_px}%`;
        box.style.height = `${(100 * h) / sample.height_px}%`;
        const badge = document.createElement("span");
        badge.textContent = `#${sample.index}`;
        if (sample.registered === false) {
          link.classList.add("gallery-unregistered");
          link.title += " · not in the 3D model: take this view again";
          badge.textContent += " · not in 3D";
        }
        link.append(img, box, badge);
        return link;
      }),
    );
    this.section.hidden = false;
  }

  url(suffix) {
    return `api/collections/${encodeURIComponent(this.name)}/reconstruction${suffix}`;
  }

  async startBuild() {
    if (!this.name) return;
    this.build.disabled = true;
    let response;
    try {
      response = await fetch(this.url(""), { method: "POST" });
    } catch {
      this.build.disabled = false;
      this.buildStatus.textContent = "The server did not answer.";
      return;
    }
    if (!response.ok) {
      this.build.disabled = false;
      this.buildStatus.textContent = (await response.text()).trim();
      return;
    }
    this.pollBuild();
  }

  async pollBuild() {
    clearTimeout(this.polling);
    const name = this.name;
    let status;
    try {
      const response = await fetch(this.url(""), { cache: "no-store" });
      if (!response.ok) return;
      status = await response.json();
    } catch {
      return;
    }
    if (name !== this.name) return;
    this.showBuild(status);
    if (status.state === "running") {
      this.polling = setTimeout(() => this.pollBuild(), BUILD_POLL_MS);
    } else if (status.state === "done") {
      this.shownKey = null; // reload the photos to mark the ones left out
      this.load(this.name, null);
    }
  }

  showBuild(status) {
    this.build.hidden = false;
    this.build.disabled = status.state === "running";
    const report = status.report;
    if (status.state === "running") {
      const stage = STAGES[status.stage] || status.stage;
      const count = status.total > 1 ? ` ${status.done}/${status.total}` : "";
      this.buildStatus.textContent = `Building the 3D model: ${stage}${count}…`;
    } else if (status.state === "failed") {
      this.buildStatus.textContent = `No 3D model: ${status.message}`;
    } else if (report) {
      const fit = report.fit
        ? `, placed in metres to ${(report.fit.residual_rms_m * 100).toFixed(1)} cm`
        : ", scale unknown";
      this.buildStatus.textContent =
        `3D model: ${report.registered} of ${report.images} photos, ${report.points} points${fit}.`;
    } else {
      this.buildStatus.textContent = "";
    }
    const built = status.state !== "running" && Boolean(report);
    this.modelZip.hidden = !built;
    this.preview.hidden = !built;
    if (built) {
      this.modelZip.href = this.url("/zip");
      this.preview.src = `${this.url("/preview.png")}?t=${encodeURIComponent(report.total_s)}`;
    }
  }
}
