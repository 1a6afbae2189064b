// The live view: reads rovisd's multipart MJPEG stream with fetch (so the token travels in a
// header) and shows each JPEG part in an <img>, with the frame's sequence number.

import { send } from "./api.js";

const HEADER_END = [13, 10, 13, 10];

function indexOf(bytes, pattern, from) {
  outer: for (let i = from; i <= bytes.length - pattern.length; i++) {
    for (let j = 0; j < pattern.length; j++) if (bytes[i + j] !== pattern[j]) continue outer;
    return i;
  }
  return -1;
}

export class LiveView {
  /** `onFrame({sequence, width, height})` after each shown frame; `onError(error)` when it stops. */
  constructor(image, { onFrame, onError }) {
    this.image = image;
    this.onFrame = onFrame;
    this.onError = onError;
    this.controller = null;
    this.url = null;
    this.sequence = 0;
    this.waiters = [];
  }

  start(cameraId, eye) {
    this.stop();
    const controller = new AbortController();
    this.controller = controller;
    const path = `/v1/cameras/${encodeURIComponent(cameraId)}/stream.mjpg?eye=${eye}`;
    this.read(path, controller.signal).catch((error) => {
      if (!controller.signal.aborted) this.onError(error);
    });
  }

  stop() {
    if (this.controller) this.controller.abort();
    this.controller = null;
  }

  /** Resolves once a frame with at least this sequence number is shown. */
  frameAtLeast(sequence) {
    if (this.sequence >= sequence) return Promise.resolve();
    return new Promise((resolve) => this.waiters.push({ sequence, resolve }));
  }

  async read(path, signal) {
    const response = await send("GET", path, { signal });
    const reader = response.body.getReader();
    let buffer = new Uint8Array(0);
    for (;;) {
      const { value, done } = await reader.read();
      if (done) throw new Error("the live view ended (the server stopped it)");
      const joined = new Uint8Array(buffer.length + value.length);
      joined.set(buffer);
      joined.set(value, buffer.length);
      buffer = joined;
      for (;;) {
        const headerEnd = indexOf(buffer, HEADER_END, 0);
        if (headerEnd < 0) break;
        const header = new TextDecoder().decode(buffer.subarray(0, headerEnd));
        const length = Number(/content-length:\s*(\d+)/i.exec(header)?.[1]);
        const sequence = Number(/x-rovis-sequence:\s*(\d+)/i.exec(header)?.[1] ?? 0);
        const start = headerEnd + HEADER_END.length;
        if (!Number.isFinite(length) || buffer.length < start + length) break;
        const jpeg = buffer.slice(start, start + length);
        buffer = buffer.slice(start + length);
        await this.show(new Blob([jpeg], { type: "image/jpeg" }), sequence, signal);
      }
    }
  }

  async show(blob, sequence, signal) {
    if (signal.aborted) return;
    const url = URL.createObjectURL(blob);
    this.image.src = url;
    try {
      await this.image.decode();
    } catch {
      // A frame that fails to decode is skipped; the next one replaces it.
    }
    if (this.url) URL.revokeObjectURL(this.url);
    this.url = url;
    if (signal.aborted) return;
    this.sequence = sequence;
    this.waiters = this.waiters.filter((waiter) => {
      if (sequence < waiter.sequence) return true;
      waiter.resolve();
      return false;
    });
    this.onFrame({ sequence });
  }
}
