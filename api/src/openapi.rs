//! The OpenAPI 3.1 document (`GET /api/openapi.json`), built from [`OPERATIONS`], the one
//! table of what the API serves: its paths, parameters and answers. A test walks the
//! table against the router, so a route cannot exist undocumented or the reverse.

use crate::AppState;
use crate::points_json::POINT_COLUMNS;
use axum::routing::get;
use axum::{Json, Router};
use serde_json::{Value, json};
use urbanflow::export::ExportFormat;
use urbanflow::types::{Maneuver, PairKind, VehicleClass};

pub fn router() -> Router<AppState> {
    Router::new().route("/api/openapi.json", get(|| async { Json(document()) }))
}

/// Where a parameter goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum In {
    Path,
    Query,
}

/// What values a parameter takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A non-negative integer.
    Id,
    /// 1 to the page cap.
    Limit,
    Number,
    Bool,
    Maneuver,
    Class,
    PairKind,
    Format,
    /// Comma-separated recording ids.
    IdList,
}

#[derive(Debug, Clone, Copy)]
pub struct Param {
    pub name: &'static str,
    pub location: In,
    pub kind: Kind,
    pub doc: &'static str,
    /// Query parameters may be required too (path parameters always are).
    pub required: bool,
}

/// How an operation is called.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    Get,
    /// With a JSON body of this component schema.
    Post(&'static str),
}

/// What a successful answer is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Answer {
    /// JSON of this component schema.
    Json(&'static str),
    /// A download: one CSV or a zip, by format.
    Download,
    /// A PNG image.
    Png,
}

#[derive(Debug, Clone, Copy)]
pub struct Operation {
    pub path: &'static str,
    pub id: &'static str,
    pub summary: &'static str,
    pub params: &'static [Param],
    pub answer: Answer,
    /// Whether the answer carries an ETag (recordings never change once written).
    pub etag: bool,
    pub method: Method,
    /// Whether the prediction model answers it (a 503 until one is trained).
    pub model: bool,
}

const fn path(name: &'static str, doc: &'static str) -> Param {
    Param {
        name,
        location: In::Path,
        kind: Kind::Id,
        doc,
        required: true,
    }
}

const fn query(name: &'static str, kind: Kind, doc: &'static str) -> Param {
    Param {
        name,
        location: In::Query,
        kind,
        doc,
        required: false,
    }
}

const RECORDING: Param = path("id", "Recording id.");
const LIMIT: Param = query("limit", Kind::Limit, "Page size (default 100).");
const FORMAT: Param = Param {
    name: "format",
    location: In::Path,
    kind: Kind::Format,
    doc: "ngsim and csv give one CSV; highd, ind and parquet a zip.",
    required: true,
};

/// Every GET operation of the API.
pub const OPERATIONS: &[Operation] = &[
    Operation {
        path: "/api/v1/health",
        id: "health",
        summary: "Liveness, tool version, the database's schema version and the prediction model in use.",
        params: &[],
        answer: Answer::Json("Health"),
        etag: false,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/recordings",
        id: "listRecordings",
        summary: "Every recording with its counts.",
        params: &[],
        answer: Answer::Json("RecordingList"),
        etag: false,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/recordings/{id}",
        id: "getRecording",
        summary: "A recording: site, fps, frames, duration, scale, counts per maneuver, class and pair kind.",
        params: &[RECORDING],
        answer: Answer::Json("Recording"),
        etag: true,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/recordings/{id}/tracks",
        id: "listTracks",
        summary: "A recording's tracks, filtered, by track id, paged by key.",
        params: &[
            RECORDING,
            query(
                "maneuver",
                Kind::Maneuver,
                "Only tracks with this maneuver.",
            ),
            query(
                "section",
                Kind::Id,
                "Only tracks with a point in this section (0 = the intersection box).",
            ),
            query(
                "lane",
                Kind::Id,
                "Only tracks with a point in this lane (of `section` when given).",
            ),
            query("class", Kind::Class, "Only vehicles of this class."),
            query(
                "from_frame",
                Kind::Id,
                "Only tracks present at or after this frame.",
            ),
            query(
                "to_frame",
                Kind::Id,
                "Only tracks present at or before this frame.",
            ),
            LIMIT,
            query(
                "after",
                Kind::Id,
                "The last track id of the previous page (see `next`).",
            ),
        ],
        answer: Answer::Json("TrackPage"),
        etag: true,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/recordings/{id}/frames/{frame}",
        id: "getFrame",
        summary: "Every vehicle's state in one frame.",
        params: &[RECORDING, path("frame", "Frame number from 0.")],
        answer: Answer::Json("Frame"),
        etag: true,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/recordings/{id}/background.png",
        id: "getBackground",
        summary: "The recording's background: the empty scene in reference-frame pixels, which trajectories are drawn on.",
        params: &[RECORDING],
        answer: Answer::Png,
        etag: true,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/tracks/{id}",
        id: "getTrack",
        summary: "One track by its database-wide id (recording × 1000000 + track).",
        params: &[
            path("id", "Database-wide track id."),
            query(
                "points",
                Kind::Bool,
                "Include the smoothed points with road coordinates, as columns.",
            ),
            query("from_frame", Kind::Id, "First frame of the points."),
            query("to_frame", Kind::Id, "Last frame of the points."),
        ],
        answer: Answer::Json("TrackDetail"),
        etag: true,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/pairs",
        id: "listPairs",
        summary: "Interacting pairs, filtered, by pair id, paged by key.",
        params: &[
            query("recording", Kind::Id, "Only pairs of this recording."),
            query("kind", Kind::PairKind, "Only pairs of this kind."),
            query(
                "first_through",
                Kind::Maneuver,
                "Only pairs whose first vehicle through the conflict point had this maneuver.",
            ),
            query(
                "max_pet_s",
                Kind::Number,
                "Only pairs with a post-encroachment time up to this, s.",
            ),
            LIMIT,
            query(
                "after",
                Kind::Id,
                "The last pair id of the previous page (see `next`).",
            ),
        ],
        answer: Answer::Json("PairPage"),
        etag: false,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/pairs/{id}",
        id: "getPair",
        summary: "One pair with both vehicles' points over the frames they share.",
        params: &[path("id", "Pair id.")],
        answer: Answer::Json("PairDetail"),
        etag: false,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/pairs/{id}/prediction",
        id: "getPairPrediction",
        summary: "The newest model's prediction for a stored pair at a frame, each vehicle as the target: direction probabilities, the probability it goes through the conflict point first, its predicted trajectory, and what it actually did.",
        params: &[
            path("id", "Pair id."),
            Param {
                name: "frame",
                location: In::Query,
                kind: Kind::Id,
                doc: "The moment to predict from: both vehicles need the model's history (2 s) up to it.",
                required: true,
            },
        ],
        answer: Answer::Json("PairPrediction"),
        etag: false,
        method: Method::Get,
        model: true,
    },
    Operation {
        path: "/api/v1/predict",
        id: "predict",
        summary: "The newest model's prediction from recent states a client sends: direction probabilities (GS/TL/TR), the probability that the target goes through the conflict point first, and its trajectory every 0.1 s over the horizon.",
        params: &[],
        answer: Answer::Json("Prediction"),
        etag: false,
        method: Method::Post("PredictRequest"),
        model: true,
    },
    Operation {
        path: "/api/v1/recordings/{id}/export/{format}",
        id: "exportRecording",
        summary: "One recording in a benchmark format, streamed.",
        params: &[RECORDING, FORMAT],
        answer: Answer::Download,
        etag: true,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/v1/export/{format}",
        id: "exportDataset",
        summary: "Several recordings (all by default) in one download, streamed; vehicle ids are database-wide.",
        params: &[
            FORMAT,
            query(
                "recordings",
                Kind::IdList,
                "Comma-separated recording ids (default: all).",
            ),
        ],
        answer: Answer::Download,
        etag: false,
        method: Method::Get,
        model: false,
    },
    Operation {
        path: "/api/openapi.json",
        id: "openapi",
        summary: "This document.",
        params: &[],
        answer: Answer::Json("OpenApi"),
        etag: false,
        method: Method::Get,
        model: false,
    },
];

fn names<T: Copy>(all: &[T], text: fn(T) -> &'static str) -> Vec<&'static str> {
    all.iter().map(|&v| text(v)).collect()
}

fn schema_of(kind: Kind) -> Value {
    match kind {
        Kind::Id => json!({"type": "integer", "minimum": 0}),
        Kind::Limit => {
            json!({"type": "integer", "minimum": 1, "maximum": crate::params::MAX_LIMIT, "default": crate::params::DEFAULT_LIMIT})
        }
        Kind::Number => json!({"type": "number", "minimum": 0}),
        Kind::Bool => json!({"type": "boolean", "default": false}),
        Kind::Maneuver => json!({"type": "string", "enum": names(Maneuver::ALL, Maneuver::as_str)}),
        Kind::Class => {
            json!({"type": "string", "enum": names(VehicleClass::ALL, VehicleClass::as_str)})
        }
        Kind::PairKind => json!({"type": "string", "enum": names(PairKind::ALL, PairKind::as_str)}),
        Kind::Format => {
            json!({"type": "string", "enum": names(&ExportFormat::ALL, ExportFormat::as_str)})
        }
        Kind::IdList => json!({"type": "string", "pattern": "^[0-9]+(,[0-9]+)*$"}),
    }
}

fn error_response(what: &str) -> Value {
    json!({"description": what, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}})
}

fn operation(op: &Operation) -> Value {
    let params: Vec<Value> = op
        .params
        .iter()
        .map(|p| {
            json!({
                "name": p.name,
                "in": match p.location { In::Path => "path", In::Query => "query" },
                "required": p.required,
                "description": p.doc,
                "schema": schema_of(p.kind),
            })
        })
        .collect();
    let ok = match op.answer {
        Answer::Json(schema) => json!({
            "description": "OK",
            "content": {"application/json": {"schema": {"$ref": format!("#/components/schemas/{schema}")}}},
        }),
        Answer::Png => json!({
            "description": "A PNG image.",
            "content": {"image/png": {"schema": {"type": "string", "contentMediaType": "image/png"}}},
        }),
        Answer::Download => json!({
            "description": "The export, streamed (Content-Disposition names the file).",
            "content": {
                "text/csv": {"schema": {"type": "string"}},
                "application/zip": {"schema": {"type": "string", "contentMediaType": "application/zip"}},
            },
        }),
    };
    let mut responses = json!({
        "200": ok,
        "400": error_response("A bad parameter (the message names it)."),
        "404": error_response("No such recording, track, pair, frame or endpoint."),
        "408": error_response("The request took too long."),
        "500": error_response("An internal error (details are logged, not sent)."),
    });
    if op.model {
        responses["503"] =
            error_response("No prediction model is trained yet (`urbanflow train`).");
        responses["422"] = error_response(
            "A history the model cannot use (too short, not finite, not near the site).",
        );
    }
    if op.etag {
        responses["200"]["headers"] = json!({"ETag": {"schema": {"type": "string"}, "description": "Send back in If-None-Match for a 304."}});
        responses["304"] =
            json!({"description": "Not modified (the If-None-Match ETag is current)."});
    }
    let mut out = json!({
        "operationId": op.id,
        "summary": op.summary,
        "parameters": params,
        "responses": responses,
    });
    if let Method::Post(schema) = op.method {
        out["requestBody"] = json!({
            "required": true,
            "content": {"application/json": {"schema": {"$ref": format!("#/components/schemas/{schema}")}}},
        });
    }
    out
}

fn object(props: Value, required: &[&str]) -> Value {
    json!({"type": "object", "properties": props, "required": required})
}

/// The small schemas the others are built of.
struct Parts {
    int: Value,
    num: Value,
    string: Value,
    nullable_int: Value,
    maneuver: Value,
    counts: Value,
    next: Value,
}

impl Parts {
    fn new() -> Parts {
        Parts {
            int: json!({"type": "integer"}),
            num: json!({"type": "number"}),
            string: json!({"type": "string"}),
            nullable_int: json!({"type": ["integer", "null"]}),
            maneuver: json!({"type": ["string", "null"], "enum": names(Maneuver::ALL, Maneuver::as_str).into_iter().map(Value::from).chain([Value::Null]).collect::<Vec<_>>()}),
            counts: json!({"type": "object", "additionalProperties": {"type": "integer"}}),
            next: json!({"type": ["string", "null"], "description": "The next page's URL; null on the last page."}),
        }
    }
}

/// `components`: every schema the operations refer to, group by group.
fn components() -> Value {
    let p = Parts::new();
    let mut schemas = serde_json::Map::new();
    for group in [
        service_schemas(&p),
        recording_schemas(&p),
        track_schemas(&p),
        pair_schemas(&p),
        // The document itself.
        json!({"OpenApi": {"type": "object"}}),
        prediction_schemas(&p),
    ] {
        if let Value::Object(group) = group {
            schemas.extend(group);
        }
    }
    json!({ "schemas": schemas })
}

/// The schemas of the errors and of the health check.
fn service_schemas(p: &Parts) -> Value {
    let Parts {
        int, num, string, ..
    } = p;
    json!({
        "Error": object(json!({"error": object(json!({"code": string, "message": string}), &["code", "message"])}), &["error"]),
        "Health": object(json!({"status": string, "version": string, "schema_version": int, "prediction_model": {"type": ["object", "null"], "description": "The model the prediction endpoints answer with (null until `urbanflow train` records one).", "properties": {"version": string, "history_s": num, "horizon_s": num}}}), &["status", "version", "schema_version", "prediction_model"]),
    })
}

/// The schemas of the recordings: their list and one in full.
fn recording_schemas(p: &Parts) -> Value {
    let Parts {
        int,
        num,
        string,
        nullable_int,
        counts,
        ..
    } = p;
    let summary = object(
        json!({"id": int, "site": string, "name": string, "fps": num, "n_frames": int, "duration_s": num, "n_tracks": int, "n_pairs": int, "created_at": string}),
        &[
            "id",
            "site",
            "name",
            "fps",
            "n_frames",
            "duration_s",
            "n_tracks",
            "n_pairs",
        ],
    );
    json!({
        "RecordingSummary": summary,
        "RecordingList": object(json!({"recordings": {"type": "array", "items": {"$ref": "#/components/schemas/RecordingSummary"}}}), &["recordings"]),
        "Recording": object(json!({
            "id": int, "site": string, "name": string, "created_at": string,
            "fps": num, "n_frames": int, "duration_s": num, "width_px": int, "height_px": int,
            "m_per_px": num, "center_ref_px": {"type": "array", "items": num},
            "start_time_ms": nullable_int, "n_tracks": int, "n_points": int,
            "maneuvers": counts, "classes": counts, "pairs": counts,
            "tool_version": string, "config": {"type": "object"},
        }), &["id", "site", "fps", "n_frames", "duration_s", "m_per_px", "maneuvers", "pairs"]),
    })
}

/// The schemas of the tracks, their points (as objects and as columns), their pages and
/// the vehicles of a frame.
fn track_schemas(p: &Parts) -> Value {
    let Parts {
        int,
        num,
        nullable_int,
        maneuver,
        next,
        ..
    } = p;
    let track = object(
        json!({
            "id": {"type": "integer", "description": "Database-wide id: recording × 1000000 + track_id."},
            "recording_id": int, "track_id": int,
            "class": schema_of(Kind::Class),
            "length_m": num, "width_m": num, "first_frame": int, "last_frame": int,
            "maneuver": maneuver,
            "entry_section": nullable_int, "exit_section": nullable_int,
        }),
        &[
            "id",
            "recording_id",
            "track_id",
            "class",
            "length_m",
            "width_m",
            "first_frame",
            "last_frame",
        ],
    );
    let road = json!({"type": ["object", "null"], "properties": {
        "section_id": int, "lane_id": int,
        "s_m": {"type": "number", "description": "Along the section's reference line from the stop line, m."},
        "d_m": {"type": "number", "description": "Across it, m, positive to the left."},
    }});
    let point = object(
        json!({
            "track_id": int, "frame": int,
            "x_m": {"type": "number", "description": "World frame: origin at the intersection centre, +x right, +y up in the reference image, m."},
            "y_m": num, "vx_mps": num, "vy_mps": num, "ax_mps2": num, "ay_mps2": num,
            "heading_rad": {"type": "number", "description": "Counter-clockwise from +x."},
            "road": road,
            "interpolated": {"type": "boolean"},
        }),
        &[
            "track_id",
            "frame",
            "x_m",
            "y_m",
            "vx_mps",
            "vy_mps",
            "heading_rad",
            "interpolated",
        ],
    );
    let with_points = json!({"allOf": [{"$ref": "#/components/schemas/Track"}, object(json!({"points": {"$ref": "#/components/schemas/PointColumns"}}), &["points"])]});
    json!({
        "Track": track,
        "TrackPoint": point,
        "PointColumns": point_columns_schema(p),
        "TrackDetail": {"oneOf": [{"$ref": "#/components/schemas/Track"}, {"$ref": "#/components/schemas/TrackWithPoints"}]},
        "TrackWithPoints": with_points,
        "TrackPage": object(json!({"recording_id": int, "tracks": {"type": "array", "items": {"$ref": "#/components/schemas/Track"}}, "next": next}), &["recording_id", "tracks", "next"]),
        "Frame": object(json!({"recording_id": int, "frame": int, "time_s": num, "vehicles": {"type": "array", "items": {"allOf": [{"$ref": "#/components/schemas/Track"}, object(json!({"state": {"$ref": "#/components/schemas/TrackPoint"}}), &["state"])]}}}), &["recording_id", "frame", "time_s", "vehicles"]),
    })
}

/// A track's points as columns ([`POINT_COLUMNS`]), as `?points=true` answers them.
fn point_columns_schema(p: &Parts) -> Value {
    let Parts {
        int, nullable_int, ..
    } = p;
    let column = |items: Value| json!({"type": "array", "items": items});
    let mut columns = serde_json::Map::new();
    columns.insert("n_points".into(), int.clone());
    for name in POINT_COLUMNS {
        let items = match name {
            "frame" => int.clone(),
            "section_id" | "lane_id" => nullable_int.clone(),
            "interpolated" => json!({"type": "boolean"}),
            _ => json!({"type": ["number", "null"]}),
        };
        columns.insert(name.into(), column(items));
    }
    let mut required: Vec<&str> = vec!["n_points"];
    required.extend(POINT_COLUMNS);
    let mut o = object(Value::Object(columns), &required);
    o["description"] = json!(
        "A track's points as columns, one array per field, all of length n_points, in frame order. Metres, m/s and m/s² are rounded to 3 decimals, headings to 4 decimals of a radian; the exports keep full precision. Road coordinates are null off the road."
    );
    o
}

/// The schemas of the pairs: one, a page of them, and one with its two vehicles.
fn pair_schemas(p: &Parts) -> Value {
    let Parts { int, num, next, .. } = p;
    let pair = object(
        json!({
            "id": int, "recording_id": int,
            "kind": schema_of(Kind::PairKind),
            "track_a": int, "track_b": int, "first_through": int,
            "vehicle_a": int, "vehicle_b": int, "first_through_vehicle": int,
            "conflict_x_m": num, "conflict_y_m": num,
            "pet_s": {"type": "number", "description": "Post-encroachment time, s."},
        }),
        &[
            "id",
            "recording_id",
            "kind",
            "track_a",
            "track_b",
            "first_through",
            "pet_s",
        ],
    );
    json!({
        "Pair": pair,
        "PairPage": object(json!({"pairs": {"type": "array", "items": {"$ref": "#/components/schemas/Pair"}}, "next": next}), &["pairs", "next"]),
        "PairDetail": {"allOf": [{"$ref": "#/components/schemas/Pair"}, object(json!({
            "window": object(json!({"from_frame": int, "to_frame": int}), &["from_frame", "to_frame"]),
            "vehicles": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"$ref": "#/components/schemas/TrackWithPoints"}},
        }), &["window", "vehicles"])]},
    })
}

/// The schemas of the prediction endpoints.
fn prediction_schemas(p: &Parts) -> Value {
    let Parts {
        int,
        num,
        string,
        maneuver,
        ..
    } = p;
    let vehicle_state = {
        let mut o = object(
            json!({
                "x_m": {"type": "number", "description": "World frame of the site: metres from the intersection centre, +x right, +y up in the reference image."},
                "y_m": num, "vx_mps": num, "vy_mps": num,
                "heading_rad": {"type": "number", "description": "Counter-clockwise from +x."},
            }),
            &["x_m", "y_m", "vx_mps", "vy_mps", "heading_rad"],
        );
        o["additionalProperties"] = json!(false);
        o
    };
    let direction = json!({"type": "string", "enum": ["GS", "TL", "TR"]});
    let prediction = object(
        json!({
            "model_version": string,
            "directions": {"type": "array", "items": object(json!({"direction": direction, "probability": num}), &["direction", "probability"])},
            "most_likely": direction,
            "target_first_probability": {"type": "number", "description": "Probability that the target goes through the conflict point first."},
            "trajectory_variant": {"type": "string", "enum": ["plain", "intention", "intention_reference"]},
            "trajectory": {"type": "array", "items": {"$ref": "#/components/schemas/PredictedPoint"}},
            "history_s": num,
        }),
        &[
            "model_version",
            "directions",
            "most_likely",
            "target_first_probability",
            "trajectory_variant",
            "trajectory",
        ],
    );
    let pair_target = object(
        json!({
            "target_vehicle": int, "other_vehicle": int,
            "actual": {"type": "array", "items": {"$ref": "#/components/schemas/PredictedPoint"}, "description": "Where the target went (as far as its track goes)."},
            "actual_direction": maneuver,
            "actual_first": {"type": "boolean"},
        }),
        &[
            "target_vehicle",
            "other_vehicle",
            "actual",
            "actual_direction",
            "actual_first",
        ],
    );
    let predictions = json!({"type": "array", "minItems": 2, "maxItems": 2, "items": {"allOf": [prediction.clone(), pair_target]}});
    json!({
        "VehicleState": vehicle_state,
        "PredictRequest": object(json!({
            "recording_id": {"type": "integer", "minimum": 0, "description": "The recording whose site the states are on: its road coordinates and lane-centre paths are used (without it, the models see no road)."},
            "target": {"type": "array", "items": {"$ref": "#/components/schemas/VehicleState"}, "description": "The target's states every 0.1 s, oldest first; at least the model's history (21 states for 2 s); the last ones are used."},
            "other": {"type": "array", "items": {"$ref": "#/components/schemas/VehicleState"}, "description": "Its counterpart's states at the same moments."},
        }), &["target", "other"]),
        "Prediction": prediction,
        "PairPrediction": object(json!({
            "pair_id": int, "recording_id": int, "frame": int, "history_s": num,
            "predictions": predictions,
        }), &["pair_id", "recording_id", "frame", "history_s", "predictions"]),
        "PredictedPoint": object(json!({"t_s": {"type": "number", "description": "Seconds after the last observed state."}, "x_m": num, "y_m": num}), &["t_s", "x_m", "y_m"]),
    })
}

/// The whole document.
pub fn document() -> Value {
    let mut paths = serde_json::Map::new();
    for op in OPERATIONS {
        let method = match op.method {
            Method::Get => "get",
            Method::Post(_) => "post",
        };
        paths.insert(op.path.to_string(), json!({method: operation(op)}));
    }
    json!({
        "openapi": "3.1.0",
        "info": {
            "title": "UrbanFlow API",
            "version": urbanflow::VERSION,
            "description": "Trajectories of vehicles at urban intersections from drone videos: recordings, tracks with road coordinates, maneuvers, interacting pairs, and exports in NGSIM, highD, inD, Parquet and CSV.",
            "license": {"name": "Apache-2.0", "identifier": "Apache-2.0"},
        },
        "paths": paths,
        "components": components(),
    })
}
