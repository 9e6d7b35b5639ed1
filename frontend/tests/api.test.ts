import { describe, expect, it } from "vitest";
import { ApiClient, ApiError, errorFromResponse, localTokenStore, TOKEN_KEY, type TokenStore } from "../src/api";

function memTokens(initial: string | null = null): TokenStore {
  let t = initial;
  return { get: () => t, set: (v) => { t = v; } };
}

function fakeFetch(status: number, body: unknown, seen: { url?: string; init?: RequestInit } = {}) {
  return async (url: string, init?: RequestInit) => {
    seen.url = url;
    seen.init = init;
    const text = body === undefined ? "" : typeof body === "string" ? body : JSON.stringify(body);
    return new Response(status === 204 ? null : text, { status });
  };
}

describe("errorFromResponse", () => {
  it("test_error_401_missing_token_asks_for_token", () => {
    const e = errorFromResponse(401, { detail: "missing bearer token" }, "The arm command");
    expect(e.status).toBe(401);
    expect(e.message).toMatch(/needs the control token/);
  });
  it("test_error_403_wrong_token_says_wrong", () => {
    expect(errorFromResponse(403, { detail: "bad token" }, "The arm command").message).toMatch(/token is wrong/);
  });
  it("test_error_409_vehicle_refusal_keeps_reason", () => {
    const e = errorFromResponse(409, { detail: "Arming denied: not landed" }, "The arm command");
    expect(e.message).toBe("The arm command was refused by the vehicle: Arming denied: not landed.");
  });
  it("test_error_422_trajectory_issues_kept_as_data", () => {
    const body = { detail: { message: "trajectory invalid", issues: [
      { index: 12, field: "qw", message: "quaternion norm 1.3 is not 1", limit: "|q| = 1 +- 1e-3" },
      { index: null, field: "t", message: "time not increasing" }] } };
    const e = errorFromResponse(422, body, "Uploading a.csv");
    expect(e.message).toBe("Uploading a.csv was rejected: trajectory invalid.");
    expect(e.issues).toHaveLength(2);
    expect(e.issues[0]).toEqual({ index: 12, field: "qw", message: "quaternion norm 1.3 is not 1", limit: "|q| = 1 +- 1e-3", t_s: null });
    expect(e.issues[1].limit).toBeNull();
  });
  it("test_error_422_fastapi_list_detail_names_field", () => {
    const e = errorFromResponse(422, { detail: [{ loc: ["body", "value"], msg: "Input should be a valid number" }] }, "Setting X");
    expect(e.message).toBe("Setting X was rejected: value: Input should be a valid number.");
  });
  it("test_error_500_non_json_body_says_internal", () => {
    expect(errorFromResponse(502, "Bad Gateway", "Listing").message).toMatch(/internal error \(HTTP 502\): Bad Gateway/);
  });
});

describe("ApiClient", () => {
  it("test_client_mutation_with_token_sends_bearer", async () => {
    const seen: { url?: string; init?: RequestInit } = {};
    const api = new ApiClient("http://gcs", memTokens("TOK"), fakeFetch(200, { accepted: true, result: 0, message: "" }, seen));
    await api.command("takeoff", 2);
    expect(seen.url).toBe("http://gcs/api/commands/takeoff");
    expect((seen.init?.headers as Record<string, string>).Authorization).toBe("Bearer TOK");
    expect(seen.init?.body).toBe(JSON.stringify({ altitude_m: 2 }));
  });
  it("test_client_read_never_sends_token", async () => {
    const seen: { url?: string; init?: RequestInit } = {};
    const api = new ApiClient("", memTokens("TOK"), fakeFetch(200, [], seen));
    await api.flights();
    expect((seen.init?.headers as Record<string, string>).Authorization).toBeUndefined();
  });
  it("test_client_error_status_throws_api_error", async () => {
    const api = new ApiClient("", memTokens(), fakeFetch(401, { detail: "no token" }));
    await expect(api.command("arm")).rejects.toMatchObject({ status: 401, name: "ApiError" });
  });
  it("test_client_network_failure_status_zero_in_words", async () => {
    const api = new ApiClient("", memTokens(), async () => { throw new TypeError("Failed to fetch"); });
    const err = await api.flights().catch((e: unknown) => e);
    expect(err).toBeInstanceOf(ApiError);
    expect((err as ApiError).status).toBe(0);
    expect((err as ApiError).message).toMatch(/cannot be reached \(Failed to fetch\)/);
  });
  it("test_client_204_returns_undefined", async () => {
    const api = new ApiClient("", memTokens("T"), fakeFetch(204, undefined));
    await expect(api.deleteFlight("f1")).resolves.toBeUndefined();
  });
  it("test_client_ws_url_follows_page_protocol", () => {
    const api = new ApiClient("", memTokens());
    expect(api.wsUrl("/api/ws/telemetry", { protocol: "https:", host: "h:1" })).toBe("wss://h:1/api/ws/telemetry");
    expect(new ApiClient("http://a:2", memTokens()).wsUrl("/x")).toBe("ws://a:2/x");
  });
  it("test_client_ids_are_url_encoded", async () => {
    const seen: { url?: string } = {};
    await new ApiClient("", memTokens(), fakeFetch(200, {}, seen)).reportWithProgress("a b/c", () => {});
    expect(seen.url).toBe("/api/flights/a%20b%2Fc/report");
  });
  it("test_report_polls_progress_until_ready", async () => {
    const answers = [
      new Response(JSON.stringify({ state: "computing", progress: 0 }), { status: 202, headers: { "Retry-After": "1" } }),
      new Response(JSON.stringify({ state: "computing", progress: 0.5 }), { status: 202, headers: { "Retry-After": "2" } }),
      new Response(JSON.stringify({ flight_id: "f1" }), { status: 200 }),
    ];
    const prefer: (string | null)[] = [];
    const fetchFn = async (_url: string, init?: RequestInit) => {
      prefer.push(new Headers(init?.headers).get("Prefer"));
      return answers.shift() as Response;
    };
    const progress: number[] = [];
    const waits: number[] = [];
    const api = new ApiClient("", memTokens(), fetchFn);
    const report = await api.reportWithProgress("f1", (f) => progress.push(f), async (ms) => { waits.push(ms); });
    expect(report.flight_id).toBe("f1");
    expect(progress).toEqual([0, 0.5]);
    expect(waits).toEqual([1000, 2000]); // as Retry-After says
    expect(prefer).toEqual(["respond-async", "respond-async", "respond-async"]);
  });
  it("test_report_error_after_polling_names_the_problem", async () => {
    const answers = [
      new Response(JSON.stringify({ progress: 0.2 }), { status: 202 }),
      new Response(JSON.stringify({ detail: "flight f1: not an MCAP file" }), { status: 422 }),
    ];
    const api = new ApiClient("", memTokens(), async () => answers.shift() as Response);
    await expect(api.reportWithProgress("f1", () => {}, async () => {})).rejects.toThrow(/not an MCAP/);
  });
});

describe("localTokenStore", () => {
  it("test_token_store_persists_in_storage", () => {
    const data = new Map<string, string>();
    const storage = { getItem: (k: string) => data.get(k) ?? null, setItem: (k: string, v: string) => { data.set(k, v); },
      removeItem: (k: string) => { data.delete(k); } } as unknown as Storage;
    const t = localTokenStore(storage);
    t.set("abc");
    expect(data.get(TOKEN_KEY)).toBe("abc");
    expect(localTokenStore(storage).get()).toBe("abc"); // a new page reads it back
    t.set(null);
    expect(data.has(TOKEN_KEY)).toBe(false);
  });
  it("test_token_store_refusing_storage_keeps_token_in_memory", () => {
    const storage = { getItem: () => { throw new Error("denied"); }, setItem: () => { throw new Error("denied"); },
      removeItem: () => { throw new Error("denied"); } } as unknown as Storage;
    const t = localTokenStore(storage);
    t.set("abc");
    expect(t.get()).toBe("abc");
  });
});
