// REST client of the ground station (docs/api.md). Every failure becomes an ApiError whose
// message is a sentence a person can act on; trajectory validation issues are kept as data.

import type {
  CampaignAnalysis, CampaignDetail, CampaignFlyResult, CampaignSummary,
  AnalysisMaps, CommandResponse, ExecutorStatus, FlightReport, FlightReview, FlightSummary, Health, LinkComponents, LogDownload,
  OnboardLog, Param, ParamMetadata, ParamsFileDiff, TrajectoryIssue, TrajectoryPreview, TrajectorySummary, VehicleState,
} from "./types";

export const TOKEN_KEY = "voliro.token";

/** Where the token lives; localStorage in the browser, replaceable in tests. */
export interface TokenStore {
  get(): string | null;
  set(token: string | null): void;
}

export function localTokenStore(storage: Storage | undefined = globalThis.localStorage): TokenStore {
  let memory: string | null = null; // used when storage is missing or refuses (private mode)
  return {
    get: () => {
      try {
        return storage?.getItem(TOKEN_KEY) ?? memory;
      } catch {
        return memory;
      }
    },
    set: (token) => {
      memory = token;
      try {
        if (token) storage?.setItem(TOKEN_KEY, token);
        else storage?.removeItem(TOKEN_KEY);
      } catch {
        // the token then lasts for this page only
      }
    },
  };
}

export class ApiError extends Error {
  /** HTTP status, or 0 when the server could not be reached. */
  readonly status: number;
  readonly issues: TrajectoryIssue[];
  /** The server's own sentence (the response's detail), e.g. a vehicle's refusal verbatim. */
  readonly detail: string | null;
  constructor(status: number, message: string, issues: TrajectoryIssue[] = [], detail: string | null = null) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.issues = issues;
    this.detail = detail;
  }
}

interface FastApiValidationItem { loc?: unknown[]; msg?: string }

/** Text of a FastAPI `detail` in whatever shape it came (string, {message, issues}, list). */
function detailText(detail: unknown): string | null {
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    // FastAPI's own request validation: [{loc: ["body", "value"], msg: "..."}]
    const parts = (detail as FastApiValidationItem[]).map((d) => {
      const where = Array.isArray(d.loc) ? d.loc.filter((p) => p !== "body").join(".") : "";
      return where ? `${where}: ${d.msg ?? "invalid"}` : (d.msg ?? "invalid");
    });
    return parts.join("; ") || null;
  }
  if (detail && typeof detail === "object" && "message" in detail) {
    const m = (detail as { message: unknown }).message;
    return typeof m === "string" ? m : null;
  }
  return null;
}

function detailIssues(detail: unknown): TrajectoryIssue[] {
  if (detail && typeof detail === "object" && !Array.isArray(detail) && "issues" in detail) {
    const issues = (detail as { issues: unknown }).issues;
    if (Array.isArray(issues)) {
      return issues.map((i: Partial<TrajectoryIssue>) => ({
        index: typeof i.index === "number" ? i.index : null,
        field: String(i.field ?? ""),
        message: String(i.message ?? ""),
        limit: i.limit == null ? null : String(i.limit),
        t_s: typeof i.t_s === "number" ? i.t_s : null,
      }));
    }
  }
  return [];
}

/** Map an HTTP error response (status + parsed JSON body or null) to an ApiError in words. */
export function errorFromResponse(status: number, body: unknown, action: string): ApiError {
  const detail = body && typeof body === "object" && "detail" in body
    ? (body as { detail: unknown }).detail : body;
  const text = detailText(detail);
  const issues = detailIssues(detail);
  let message: string;
  switch (status) {
    case 401:
      message = `${action} needs the control token: enter it in the Token box at the top right.`;
      break;
    case 403:
      message = `${action} was refused: the control token is wrong. Enter the token the ground station printed.`;
      break;
    case 404:
      message = `${action} failed: ${text ?? "not found"}.`;
      break;
    case 409:
      message = `${action} was refused by the vehicle: ${text ?? "conflict"}.`;
      break;
    case 413:
      message = `${action} failed: the file is too large (max 5 MB).`;
      break;
    case 422:
      message = `${action} was rejected: ${text ?? "invalid input"}.`;
      break;
    default:
      message = status >= 500
        ? `${action} failed: the ground station had an internal error (HTTP ${status})${text ? `: ${text}` : ""}.`
        : `${action} failed (HTTP ${status})${text ? `: ${text}` : ""}.`;
  }
  return new ApiError(status, message.replace(/\.\.$/, "."), issues, text ?? null);
}

export function networkError(action: string, cause: unknown): ApiError {
  const why = cause instanceof Error ? cause.message : String(cause);
  return new ApiError(0, `${action} failed: the ground station cannot be reached (${why}).`);
}

type FetchFn = (input: string, init?: RequestInit) => Promise<Response>;

export class ApiClient {
  readonly base: string;
  private readonly fetchFn: FetchFn;
  readonly tokens: TokenStore;

  constructor(base = "", tokens: TokenStore = localTokenStore(), fetchFn?: FetchFn) {
    this.base = base.replace(/\/$/, "");
    this.tokens = tokens;
    this.fetchFn = fetchFn ?? ((i, init) => fetch(i, init));
  }

  get hasToken(): boolean {
    return !!this.tokens.get();
  }

  url(path: string): string {
    return `${this.base}${path}`;
  }

  /** ws:// URL for a path, relative to the page when no base is set. */
  wsUrl(path: string, loc: { protocol: string; host: string } = globalThis.location): string {
    if (this.base) return this.base.replace(/^http/, "ws") + path;
    return `${loc.protocol === "https:" ? "wss:" : "ws:"}//${loc.host}${path}`;
  }

  async request<T>(method: string, path: string, action: string, body?: unknown): Promise<T> {
    const headers: Record<string, string> = { Accept: "application/json" };
    const token = this.tokens.get();
    if (token && method !== "GET") headers.Authorization = `Bearer ${token}`;
    let payload: BodyInit | undefined;
    if (body instanceof FormData) payload = body;
    else if (body !== undefined) {
      headers["Content-Type"] = "application/json";
      payload = JSON.stringify(body);
    }
    let res: Response;
    try {
      res = await this.fetchFn(this.url(path), { method, headers, body: payload });
    } catch (e) {
      throw networkError(action, e);
    }
    if (res.status === 204) return undefined as T;
    const text = await res.text();
    let parsed: unknown = null;
    if (text) {
      try { parsed = JSON.parse(text); } catch { parsed = text; }
    }
    if (!res.ok) throw errorFromResponse(res.status, parsed, action);
    return parsed as T;
  }

  health() { return this.request<Health>("GET", "/api/health", "Reading the ground-station status"); }
  state() { return this.request<VehicleState>("GET", "/api/state", "Reading the vehicle state"); }
  linkComponents() { return this.request<LinkComponents>("GET", "/api/link/components", "Reading the components on the link"); }

  async checkToken(token: string): Promise<boolean> {
    let res: Response;
    try {
      res = await this.fetchFn(this.url("/api/auth/check"), { headers: { Authorization: `Bearer ${token}` } });
    } catch (e) {
      throw networkError("Checking the token", e);
    }
    if (!res.ok) throw errorFromResponse(res.status, await res.json().catch(() => null), "Checking the token");
    const body = (await res.json()) as { valid: boolean };
    return body.valid;
  }

  command(name: "arm" | "disarm" | "takeoff" | "land" | "hold", altitude_m?: number) {
    const body = name === "takeoff" && altitude_m !== undefined ? { altitude_m } : {};
    return this.request<CommandResponse>("POST", `/api/commands/${name}`, `The ${name} command`, body);
  }

  params() { return this.request<Param[]>("GET", "/api/params", "Reading the parameters"); }
  paramMetadata() { return this.request<ParamMetadata>("GET", "/api/params/metadata", "Reading the parameter descriptions"); }
  paramsFileDiff(file: File | Blob, filename: string) {
    const form = new FormData();
    form.append("file", file, filename);
    return this.request<ParamsFileDiff>("POST", "/api/params/file/diff", "Comparing the parameter file", form);
  }
  setParam(name: string, value: number) {
    return this.request<Param>("PUT", `/api/params/${encodeURIComponent(name)}`, `Setting ${name}`, { value });
  }

  trajectories() { return this.request<TrajectorySummary[]>("GET", "/api/trajectories", "Listing the trajectories"); }
  uploadTrajectory(file: File | Blob, filename: string) {
    const form = new FormData();
    form.append("file", file, filename);
    return this.request<TrajectorySummary>("POST", "/api/trajectories", `Uploading ${filename}`, form);
  }
  preview(id: string, n = 300) {
    return this.request<TrajectoryPreview>("GET", `/api/trajectories/${encodeURIComponent(id)}/preview?n=${n}`, "Loading the preview");
  }
  showInView(id: string) {
    return this.request<void>("POST", `/api/trajectories/${encodeURIComponent(id)}/show`, "Showing the path in the 3D view");
  }
  deleteTrajectory(id: string) {
    return this.request<void>("DELETE", `/api/trajectories/${encodeURIComponent(id)}`, "Deleting the trajectory");
  }
  execute(id: string) {
    return this.request<ExecutorStatus>("POST", `/api/trajectories/${encodeURIComponent(id)}/execute`, "Executing the trajectory");
  }
  executor() { return this.request<ExecutorStatus>("GET", "/api/executor", "Reading the executor"); }
  abort() { return this.request<ExecutorStatus>("POST", "/api/executor/abort", "Aborting the trajectory"); }

  flights() { return this.request<FlightSummary[]>("GET", "/api/flights", "Listing the flights"); }
  flight(id: string) { return this.request<FlightSummary>("GET", `/api/flights/${encodeURIComponent(id)}`, "Reading the flight"); }
  /** The report, polled with `Prefer: respond-async` (docs/api.md "Report cache and progress"):
   * ``onProgress(0..1)`` while the ground station computes it, resolved with it when ready. */
  async reportWithProgress(id: string, onProgress: (fraction: number) => void,
    wait: (ms: number) => Promise<void> = (ms) => new Promise((r) => setTimeout(r, ms))): Promise<FlightReport> {
    const action = "Loading the flight report";
    const path = `/api/flights/${encodeURIComponent(id)}/report`;
    for (;;) {
      let res: Response;
      try {
        res = await this.fetchFn(this.url(path), { headers: { Accept: "application/json", Prefer: "respond-async" } });
      } catch (e) {
        throw networkError(action, e);
      }
      const parsed: unknown = await res.json().catch(() => null);
      if (res.status !== 202) {
        if (!res.ok) throw errorFromResponse(res.status, parsed, action);
        return parsed as FlightReport;
      }
      const progress = (parsed as { progress?: unknown } | null)?.progress;
      onProgress(typeof progress === "number" && Number.isFinite(progress) ? Math.min(1, Math.max(0, progress)) : 0);
      const retryS = Number(res.headers.get("Retry-After"));
      await wait(1000 * (Number.isFinite(retryS) && retryS > 0 ? Math.min(retryS, 5) : 1));
    }
  }
  review(id: string) { return this.request<FlightReview>("GET", `/api/flights/${encodeURIComponent(id)}/review`, "Loading the flight review"); }
  /** Upload a ULog to POST /api/flights/import; ``onProgress(sent, total)`` as the bytes go
   * (XMLHttpRequest: fetch reports no upload progress). Resolves with the new flight. */
  importFlight(file: File | Blob, filename: string, onProgress?: (sent: number, total: number) => void,
    makeXhr: () => XMLHttpRequest = () => new XMLHttpRequest()): Promise<FlightSummary> {
    const action = `Importing ${filename}`;
    return new Promise((resolve, reject) => {
      const xhr = makeXhr();
      xhr.open("POST", this.url("/api/flights/import"));
      xhr.setRequestHeader("Accept", "application/json");
      const token = this.tokens.get();
      if (token) xhr.setRequestHeader("Authorization", `Bearer ${token}`);
      xhr.upload.onprogress = (e) => { if (e.lengthComputable) onProgress?.(e.loaded, e.total); };
      xhr.onerror = () => reject(networkError(action, new Error("the upload was interrupted")));
      xhr.onload = () => {
        let parsed: unknown = null;
        try { parsed = xhr.responseText ? JSON.parse(xhr.responseText) : null; } catch { parsed = xhr.responseText; }
        if (xhr.status >= 200 && xhr.status < 300) resolve(parsed as FlightSummary);
        else if (xhr.status === 413) reject(new ApiError(413, `${action} failed: ${detailText((parsed as { detail?: unknown } | null)?.detail) ?? "the file is too large"}.`));
        else reject(errorFromResponse(xhr.status, parsed, action));
      };
      const form = new FormData();
      form.append("file", file, filename);
      xhr.send(form);
    });
  }
  deleteFlight(id: string) { return this.request<void>("DELETE", `/api/flights/${encodeURIComponent(id)}`, "Deleting the flight"); }
  mcapUrl(id: string) { return this.url(`/api/flights/${encodeURIComponent(id)}/mcap`); }

  vehicleLogs() { return this.request<OnboardLog[]>("GET", "/api/vehicle/logs", "Listing the onboard logs"); }
  startLogDownload(id: OnboardLog["id"]) {
    return this.request<LogDownload>("POST", `/api/vehicle/logs/${id}/download`, `Downloading onboard log ${id}`);
  }
  logDownload(id: OnboardLog["id"]) {
    return this.request<LogDownload>("GET", `/api/vehicle/logs/${id}/download`, `Downloading onboard log ${id}`);
  }
  logFileUrl(id: OnboardLog["id"]) { return this.url(`/api/vehicle/logs/${id}/file`); }

  maps(n = 2000) { return this.request<AnalysisMaps>("GET", `/api/analysis/maps?n=${n}`, "Loading the analysis maps"); }

  campaigns() { return this.request<CampaignSummary[]>("GET", "/api/campaigns", "Listing the campaigns"); }
  campaign(id: string) { return this.request<CampaignDetail>("GET", `/api/campaigns/${encodeURIComponent(id)}`, "Reading the campaign"); }
  campaignAnalysis(id: string) {
    return this.request<CampaignAnalysis>("GET", `/api/campaigns/${encodeURIComponent(id)}/analysis`, "Loading the campaign's analysis");
  }
  registerCampaign(path: string) { return this.request<CampaignSummary>("POST", "/api/campaigns", "Registering the campaign", { path }); }
  refreshCampaign(id: string) {
    return this.request<CampaignSummary>("POST", `/api/campaigns/${encodeURIComponent(id)}/refresh`, "Re-reading the campaign");
  }
  flyCampaignFlight(id: string, index: number) {
    return this.request<CampaignFlyResult>("POST", `/api/campaigns/${encodeURIComponent(id)}/flights/${index}/fly`,
      `Flying campaign flight ${index} in the simulator`);
  }
}
