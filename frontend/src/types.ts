// Types of the ground-station REST/WebSocket contract (docs/api.md). SI units in field names,
// quaternions wxyz, world ENU / body FLU. A quantity the vehicle does not report is null.
//
// The API's types are generated from its OpenAPI document into ./generated/openapi.d.ts
// (`npm run gen:api`; tests/backend/test_contracts.py fails when it is stale): these are
// their names for the rest of the app, nothing here is written by hand but the few types the
// document has no schema for.

import type { components } from "./generated/openapi";

type Schemas = components["schemas"];

export type Health = Schemas["Health"];
export type LinkInfo = Schemas["LinkInfo"];
export type LinkState = LinkInfo["state"];
export type RotorState = Schemas["RotorState"];
export type ArmState = Schemas["ArmState"];
export type ExecutorStatus = Schemas["ExecutorStatus"];
export type ExecutorState = ExecutorStatus["state"];
export type VehicleState = Schemas["VehicleState"];
export type CommandResponse = Schemas["CommandResponse"];
export type Param = Schemas["Param"];
export type ParamMetadata = Schemas["ParamMetadata"];
export type ParamMeta = Schemas["ParamMeta"];
export type ParamsFileDiff = Schemas["ParamsFileDiff"];
export type ParamFileChange = Schemas["ParamFileChange"];
export type TrajectorySummary = Schemas["TrajectorySummary"];
export type TrajectoryPreview = Schemas["TrajectoryPreview"];
export type FlightSummary = Schemas["FlightSummary"];
export type FlightStatus = FlightSummary["status"];
export type FlightReport = Schemas["FlightReport"];
export type OnboardLog = Schemas["OnboardLog"];
export type LogDownload = Schemas["LogDownloadStatus"];
export type AnalysisMaps = Schemas["AnalysisMaps"];
export type FlightReview = Schemas["FlightReview"];
export type LinkComponents = Schemas["LinkComponents"];
export type LinkComponent = Schemas["LinkComponent"];

/** One problem of a rejected trajectory upload, as api.ts reads it from the 422 body's
 * `detail.issues` (that body has no schema in the OpenAPI document). */
export interface TrajectoryIssue {
  index: number | null;
  field: string;
  message: string;
  limit: string | null;
  /** time of the sample, s, when the server knows it */
  t_s?: number | null;
}

export type VehicleMessage = Schemas["VehicleMessage"];
export type ClockState = Schemas["ClockState"];

export type CampaignSummary = Schemas["CampaignSummary"];
export type CampaignDetail = Schemas["CampaignDetail"];
export type CampaignFlight = Schemas["CampaignFlight"];
export type CampaignAnalysis = Schemas["CampaignAnalysis"];
export type CampaignHistogram = Schemas["Histogram"];
export type CampaignSensitivity = Schemas["Sensitivity"];
export type CampaignPareto = Schemas["ParetoFront"];
export type CampaignFlyResult = Schemas["CampaignFlyResult"];
