// The photos of the collection being made (or the last one), newest first.

const SHOWN = 24;
const MIN_REFRESH_MS = 2000;

export class Gallery {
  constructor(section) {
    this.section = section;
    this.grid = section.querySelector("#gallery-grid");
    this.title = section.querySelector("#gallery-name");
    this.zip = section.querySelector("#gallery-zip");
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
        link.append(img, box, badge);
        return link;
      }),
    );
    this.section.hidden = false;
  }
}
