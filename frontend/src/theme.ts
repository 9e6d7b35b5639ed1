// Light and dark theme: follows the system setting (prefers-color-scheme) unless the user
// picks one in the header (remembered in localStorage). The resolved theme is set as
// <html data-theme="light|dark">, which theme.css keys its colours on; plots drawn on canvases
// take their ink from plotInk() and redraw when the theme changes (src/plots.ts).

import { h } from "./dom";

export type ThemeChoice = "system" | "light" | "dark";
export type Theme = "light" | "dark";
export const THEME_KEY = "voliro.theme";
const CHOICES: ThemeChoice[] = ["system", "light", "dark"];

/** A stored value as a choice; anything unknown (or nothing) means "follow the system". */
export function parseChoice(v: string | null | undefined): ThemeChoice {
  return CHOICES.includes(v as ThemeChoice) ? (v as ThemeChoice) : "system";
}

export function resolveTheme(choice: ThemeChoice, systemDark: boolean): Theme {
  return choice === "system" ? (systemDark ? "dark" : "light") : choice;
}

/** Colours of what plots draw themselves (axes, grid, labels, frames), per theme. */
export interface PlotInk { text: string; axis: string; grid: string; frame: string; missing: [number, number, number] }
export const PLOT_INK: Record<Theme, PlotInk> = {
  light: { text: "#1b1d21", axis: "#3a3f48", grid: "rgba(0, 0, 0, 0.09)", frame: "#b8bdc6", missing: [200, 200, 200] },
  dark: { text: "#dfe3ea", axis: "#c3c8d2", grid: "rgba(255, 255, 255, 0.13)", frame: "#59606c", missing: [90, 94, 102] },
};

let current: Theme = "light";
let choice: ThemeChoice = "system";
const listeners = new Set<(t: Theme) => void>();

export function currentTheme(): Theme { return current; }
export function plotInk(): PlotInk { return PLOT_INK[current]; }

/** Called with the new theme whenever it changes; returns the unsubscribe. */
export function onThemeChange(cb: (t: Theme) => void): () => void {
  listeners.add(cb);
  return () => listeners.delete(cb);
}

function storedChoice(): ThemeChoice {
  try { return parseChoice(globalThis.localStorage?.getItem(THEME_KEY)); } catch { return "system"; }
}

const systemQuery = (): MediaQueryList | null =>
  typeof matchMedia === "function" ? matchMedia("(prefers-color-scheme: dark)") : null;

function apply(): void {
  const next = resolveTheme(choice, systemQuery()?.matches ?? false);
  const root = document.documentElement;
  root.dataset.theme = next;
  root.dataset.themeChoice = choice;
  root.style.colorScheme = next; // native controls, scrollbars and dialogs follow
  if (next === current) return;
  current = next;
  for (const cb of listeners) cb(next);
}

/** Apply the stored choice now and follow the system setting while on "system". */
export function initTheme(): void {
  choice = storedChoice();
  current = resolveTheme(choice, systemQuery()?.matches ?? false);
  apply();
  systemQuery()?.addEventListener("change", apply);
}

export function setThemeChoice(c: ThemeChoice): void {
  choice = c;
  try { localStorage.setItem(THEME_KEY, c); } catch { /* private mode: this page only */ }
  apply();
}

/** The header's theme picker: system (the default), light, dark. */
export function themeControl(): HTMLElement {
  const select = h("select", { id: "theme", "data-testid": "theme-select" },
    h("option", { value: "system" }, "system"), h("option", { value: "light" }, "light"), h("option", { value: "dark" }, "dark"));
  select.value = choice;
  select.addEventListener("change", () => setThemeChoice(parseChoice(select.value)));
  return h("span", { class: "theme-pick" }, h("label", { for: "theme" }, "Theme"), select);
}
