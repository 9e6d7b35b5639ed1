/// <reference types="vitest" />
import { defineConfig } from "vite";

// The backend serves dist/ at "/", so assets use relative paths; `npm run dev` proxies /api
// to a running ground station (VOLIRO_GCS_URL, default http://127.0.0.1:8000).
const backend = process.env.VOLIRO_GCS_URL ?? "http://127.0.0.1:8000";

export default defineConfig({
  base: "./",
  build: { outDir: "dist", target: "es2022", sourcemap: false, chunkSizeWarningLimit: 400 },
  server: {
    host: "127.0.0.1",
    proxy: { "/api": { target: backend, ws: true, changeOrigin: true } },
  },
  test: { environment: "node", include: ["tests/**/*.test.ts"] },
});
