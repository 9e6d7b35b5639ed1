// Hash routes: #/live (default), #/trajectories, #/trajectories/<id> (that one selected),
// #/flights, #/flights/<id>, #/flights/<id>/<plot> (the report scrolled to one plot: a
// shareable URL per plot), #/campaigns, #/campaigns/<id>.

export type Route =
  | { page: "live" }
  | { page: "trajectories"; trajectoryId?: string }
  | { page: "flights" }
  | { page: "report"; flightId: string; plot?: string }
  | { page: "campaigns"; campaignId?: string }
  | { page: "notfound"; path: string };

export function parseHash(hash: string): Route {
  const path = hash.replace(/^#/, "").replace(/^\/+/, "").replace(/\/+$/, "");
  const parts = path.split("/").filter(Boolean).map((p) => {
    try { return decodeURIComponent(p); } catch { return p; }
  });
  if (parts.length === 0 || (parts.length === 1 && parts[0] === "live")) return { page: "live" };
  if (parts.length === 1 && parts[0] === "trajectories") return { page: "trajectories" };
  if (parts.length === 2 && parts[0] === "trajectories") return { page: "trajectories", trajectoryId: parts[1] };
  if (parts.length === 1 && parts[0] === "campaigns") return { page: "campaigns" };
  if (parts.length === 2 && parts[0] === "campaigns") return { page: "campaigns", campaignId: parts[1] };
  if (parts.length === 1 && parts[0] === "flights") return { page: "flights" };
  if (parts.length === 2 && parts[0] === "flights") return { page: "report", flightId: parts[1] };
  if (parts.length === 3 && parts[0] === "flights") return { page: "report", flightId: parts[1], plot: parts[2] };
  return { page: "notfound", path: `/${path}` };
}

export function hrefOf(route: Route): string {
  switch (route.page) {
    case "live": return "#/live";
    case "trajectories": return `#/trajectories${route.trajectoryId ? `/${encodeURIComponent(route.trajectoryId)}` : ""}`;
    case "campaigns": return `#/campaigns${route.campaignId ? `/${encodeURIComponent(route.campaignId)}` : ""}`;
    case "flights": return "#/flights";
    case "report": return `#/flights/${encodeURIComponent(route.flightId)}${route.plot ? `/${encodeURIComponent(route.plot)}` : ""}`;
    case "notfound": return `#${route.path}`;
  }
}
