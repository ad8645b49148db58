// The page: loads an MP4 (from the server's files, a URL or a dropped file) or opens a live
// session with `mp4fba serve`, decodes its FBA track with the JavaScript decoder, and poses
// the exported avatar frame by frame with the audio as the clock.
import { decodeFba, loadTables } from "../fba/index.js";
import { joinSamples, readMp4 } from "./mp4.js";
import { bodyValues, faceAmplitudes, frameAt, frameTimes, parseHighLevel } from "./timeline.js";
import { View } from "./view.js";
import { LiveSession } from "./live.js";
import { FrameStats, PAGE_TEXT, RENDER, TIMELINE } from "./stats.js";

const TEXT_EVERY_MS = 250; // the clock and the seek bar while playing: 4 times a second

const $ = (id) => document.getElementById(id);
const tables = loadTables(async (name) => text(`tables/${name}`));
const highLevel = Promise.all([text("tables/highlevel.tsv"), text("tables/viseme_poses.tsv")])
  .then(([sets, poses]) => parseHighLevel(sets, poses));

async function text(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: ${response.status} ${response.statusText}`);
  return response.text();
}

async function bytes(url, init) {
  const response = await fetch(url, init);
  if (!response.ok) {
    let detail = `${response.status} ${response.statusText}`;
    try { detail = (await response.json()).message ?? detail; } catch { /* not JSON */ }
    throw new Error(`${url}: ${detail}`);
  }
  return response.arrayBuffer();
}

/** Everything one loaded animation needs to be shown at any time. */
class Animation {
  constructor(decoded, firstTime, hl) {
    this.times = frameTimes(decoded.frames, firstTime);
    this.faps = decoded.face ? faceAmplitudes(decoded.face, hl) : null;
    this.baps = decoded.body ? bodyValues(decoded.body) : null;
    this.frames = decoded.frames.length;
    this.fps = decoded.fps;
    this.duration = this.frames ? this.times[this.frames - 1] + 1 / this.fps : 0;
  }

  at(t) {
    const i = frameAt(this.times, t);
    if (i < 0) return { index: -1, faps: this.faps && new Float64Array(68), baps: this.baps && new Float64Array(296) };
    return { index: i, faps: this.faps?.subarray(i * 68, i * 68 + 68) ?? null,
      baps: this.baps?.subarray(i * 296, i * 296 + 296) ?? null };
  }
}

class Player {
  constructor() {
    this.view = new View($("view"));
    this.audio = $("audio");
    this.animation = null;
    this.playing = false;
    this.wallStart = 0;
    this.wallOffset = 0;
    this.live = null;
    this.stats = new FrameStats();
    this.textAt = -Infinity;
    this.shownRate = "";
    this.wire();
    requestAnimationFrame((now) => this.tick(now));
  }

  wire() {
    $("load").onclick = () => this.guard(() => this.openUrl($("url").value.trim()));
    $("file").onchange = (e) => e.target.files[0] && this.guard(() => this.openFile(e.target.files[0]));
    const stage = $("stage");
    stage.ondragover = (e) => { e.preventDefault(); stage.classList.add("drop"); };
    stage.ondragleave = () => stage.classList.remove("drop");
    stage.ondrop = (e) => {
      e.preventDefault();
      stage.classList.remove("drop");
      const file = e.dataTransfer.files[0];
      if (file) this.guard(() => this.openFile(file));
    };
    $("play").onclick = () => (this.playing ? this.pause() : this.play());
    $("seek").oninput = (e) => this.seek(Number(e.target.value));
    $("say").onclick = () => this.guard(() => this.say($("text").value));
    $("text").onkeydown = (e) => { if (e.key === "Enter") $("say").click(); };
  }

  /** Run an action; a failure becomes a visible message and the page goes on. */
  async guard(action) {
    try {
      this.message("");
      return await action();
    } catch (error) {
      this.message(error.message ?? String(error));
      return undefined;
    }
  }

  message(text) {
    const box = $("message");
    box.textContent = text;
    box.hidden = !text;
  }

  async openUrl(url) {
    if (!url) throw new Error("give the URL of an MP4 file");
    const buffer = await bytes(url);
    await this.openBuffer(buffer, url, { body: buffer });
  }

  async openFile(file) {
    const buffer = await file.arrayBuffer();
    await this.openBuffer(buffer, file.name, { body: buffer });
  }

  /** A server file of --files DIR, by its relative path. */
  async openServerFile(path) {
    await this.openBuffer(await bytes(`/files/${path}`), path, { view: `view.json?file=${encodeURIComponent(path)}` });
  }

  async openBuffer(buffer, name, { view, body }) {
    this.pause();
    this.closeLive();
    const mp4 = readMp4(buffer.slice(0));
    const decoded = decodeFba(mp4.fba.stream, await tables);
    const animation = new Animation(decoded, mp4.fba.firstTime, await highLevel);
    const size = `width=${$("view").width}&height=${$("view").height}`;
    const setup = view
      ? JSON.parse(new TextDecoder().decode(await bytes(`${view}&${size}`)))
      : JSON.parse(new TextDecoder().decode(await bytes(`view.json?${size}`, { method: "POST", body })));
    await this.view.loadAvatar(await bytes(setup.avatar));
    this.view.setCamera(setup.camera);
    await this.view.simplify();
    this.animation = animation;
    this.name = name;
    if (mp4.audio) {
      this.audio.src = URL.createObjectURL(new Blob([buffer], { type: "video/mp4" }));
    } else {
      this.audio.removeAttribute("src");
    }
    this.hasAudio = mp4.audio;
    this.wallOffset = 0;
    const seek = $("seek");
    seek.max = String(animation.duration);
    seek.value = "0";
    seek.disabled = false;
    $("play").disabled = false;
    this.draw(0);
  }

  now() {
    if (this.live) return this.live.clock();
    if (this.hasAudio) return this.audio.currentTime;
    return this.playing ? this.wallOffset + (performance.now() - this.wallStart) / 1000 : this.wallOffset;
  }

  play() {
    if (!this.animation) return;
    this.playing = true;
    $("play").textContent = "Pause";
    if (this.hasAudio) this.audio.play().catch(() => { /* no sound device: the clock still runs */ });
    this.wallStart = performance.now();
  }

  pause() {
    if (!this.playing) return;
    this.wallOffset = this.now();
    this.playing = false;
    $("play").textContent = "Play";
    if (this.hasAudio) this.audio.pause();
  }

  seek(t) {
    if (this.hasAudio) this.audio.currentTime = t;
    this.wallOffset = t;
    this.wallStart = performance.now();
    this.draw(t);
  }

  /** Show time t now (tests call this through window.mp4fbaPlayer); the page's text too
   * unless `text` is false. */
  draw(t, text = true) {
    const a = this.animation;
    if (!a) return -1;
    const stats = this.stats;
    stats.begin();
    const shown = a.at(t);
    this.lastShown = { t, index: shown.index, faps: shown.faps && Array.from(shown.faps) };
    stats.lap(TIMELINE);
    this.view.pose(shown.faps, shown.baps, stats);
    this.view.render();
    stats.lap(RENDER);
    if (text) {
      $("clock").textContent = `frame ${shown.index + 1} / ${a.frames}  ${t.toFixed(2)} s`;
      if (!this.live) $("seek").value = String(t);
    }
    return shown.index;
  }

  tick(now) {
    requestAnimationFrame((later) => this.tick(later));
    if (this.live) this.live.refresh();
    if (!this.animation || (!this.playing && !this.live)) return;
    const t = this.now();
    if (!this.live && t >= this.animation.duration) this.pause();
    // the page's text changes a few times a second: each change is laid out and painted again
    const text = (!this.playing && !this.live) || now - this.textAt >= TEXT_EVERY_MS;
    if (text) this.textAt = now;
    this.draw(t, text);
    const rate = `${this.stats.shown(now)} frames/s`;
    if (text && rate !== this.shownRate) {
      $("fps").textContent = rate;
      this.shownRate = rate;
    }
    this.stats.lap(PAGE_TEXT);
  }

  // -- live ---------------------------------------------------------------------------------
  async say(text) {
    if (!text.trim()) throw new Error("type something to say");
    if (!this.live) await this.openLive();
    this.live.say(text);
    $("text").value = "";
  }

  async openLive() {
    this.pause();
    const size = `width=${$("view").width}&height=${$("view").height}`;
    const setup = JSON.parse(new TextDecoder().decode(await bytes(`view.json?live=1&${size}`)));
    await this.view.loadAvatar(await bytes(setup.avatar));
    this.view.setCamera(setup.camera);
    await this.view.simplify();
    this.live = new LiveSession({
      tables: await tables,
      highLevel: await highLevel,
      onAnimation: (animation) => { this.animation = animation; },
      makeAnimation: (decoded, hl) => new Animation(decoded, 0, hl),
      onStatus: (status) => { $("live").textContent = status; },
      onError: (error) => this.message(error),
      joinSamples,
    });
    await this.live.open();
    $("play").disabled = true;
    $("seek").disabled = true;
  }

  closeLive() {
    if (this.live) this.live.close();
    this.live = null;
    $("live").textContent = "";
  }
}

async function listFiles() {
  try {
    const listing = await fetch("/files/");
    if (!listing.ok) return;
    const { files } = await listing.json();
    const list = $("files");
    for (const path of files.filter((f) => f.endsWith(".mp4"))) {
      const item = document.createElement("li");
      const link = document.createElement("a");
      link.href = `?file=${encodeURIComponent(path)}`;
      link.textContent = path;
      link.onclick = (e) => { e.preventDefault(); window.mp4fbaPlayer.guard(() => window.mp4fbaPlayer.openServerFile(path)); };
      item.append(link);
      list.append(item);
    }
  } catch { /* no file list: the server runs without --files */ }
}

const player = new Player();
window.mp4fbaPlayer = player;
const params = new URLSearchParams(location.search);
player.ready = (async () => {
  await Promise.all([tables, highLevel]);
  if (params.get("file")) await player.guard(() => player.openServerFile(params.get("file")));
  else if (params.get("src")) await player.guard(() => player.openUrl(params.get("src")));
  await listFiles();
  return true;
})();
