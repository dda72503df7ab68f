//! An ONNX graph to the firmware's dense layers and input normaliser.
//!
//! The graph must be one chain from its one input to its one output. Along it:
//!
//! - before the first layer, `Sub`, `Add`, `Div` and `Mul` by constants (a scalar or one per
//!   input) make the normaliser `(x - mean) / divisor`, which becomes the image's
//!   `obs_mean` and `obs_var = divisor^2 - 1e-8` (the firmware divides by
//!   `sqrt(var + 1e-8)`), as Isaac Lab's exporter writes rsl_rl's empirical normaliser;
//! - `Gemm` (`transA = 0`, any `transB`, `alpha`, `beta`) or `MatMul` by a constant `[in,
//!   out]` matrix, then `Add` (or `Sub`) of a bias, make a dense layer;
//! - `Elu` (`alpha`), `Relu`, `LeakyRelu` (`alpha`) or `Tanh` after a layer is its
//!   activation; a layer with none is linear;
//! - `Identity` anywhere, and `Constant` nodes, are read through; a node whose inputs are all
//!   constants (`Add`, `Sub`, `Mul`, `Div`) is evaluated (an exporter that did not fold
//!   `std + eps`).
//!
//! Anything else is refused with the node's name and op. The input must be a float tensor
//! `[batch, width]` with `batch` 1 or symbolic.

use std::collections::HashMap;

use firmware::shaped::{Activation, Layer};

use super::proto::{attribute_type, data_type, GraphProto, NodeProto, TensorProto, ValueInfoProto};
use super::OnnxError;

/// A constant tensor, as f32 (from FLOAT or DOUBLE data).
#[derive(Clone, Debug, PartialEq)]
pub struct Constant {
    /// Its shape.
    pub dims: Vec<usize>,
    /// Its values, row-major.
    pub values: Vec<f32>,
}

impl Constant {
    fn len(&self) -> usize {
        self.values.len()
    }
}

/// What the graph computes, in the firmware's terms.
#[derive(Clone, Debug, PartialEq)]
pub struct Network {
    /// The graph input's name.
    pub input: String,
    /// The graph output's name.
    pub output: String,
    /// The layers, input first.
    pub layers: Vec<Layer>,
    /// Per layer: weights `[outputs, inputs]` row-major, then biases.
    pub params: Vec<f32>,
    /// The normaliser folded from the graph: `(mean, var)` per input, or `None` for none.
    pub normaliser: Option<(Vec<f32>, Vec<f32>)>,
    /// The float initializers and constants by name (a spec may name them).
    pub constants: HashMap<String, Constant>,
}

/// The values of `t` as f32; `None` for a tensor of another type (an INT64 shape, say).
pub fn tensor_values(t: &TensorProto, what: &str) -> Result<Option<Constant>, OnnxError> {
    let bad = |why: String| OnnxError::Tensor { name: what.to_string(), why };
    if t.data_location == 1 {
        return Err(bad("external data outside the graph's initializers is not read".into()));
    }
    let mut dims = Vec::with_capacity(t.dims.len());
    let mut count: usize = 1;
    for &d in &t.dims {
        let d = usize::try_from(d).map_err(|_| bad(format!("dimension {d} in {:?}", t.dims)))?;
        count = count.checked_mul(d).ok_or_else(|| bad(format!("shape {:?} overflows", t.dims)))?;
        dims.push(d);
    }
    let values: Vec<f32> = match t.data_type {
        data_type::FLOAT if !t.raw_data.is_empty() => {
            if t.raw_data.len() != count.saturating_mul(4) {
                return Err(bad(format!("{} raw bytes for shape {:?} of FLOAT", t.raw_data.len(), t.dims)));
            }
            t.raw_data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
        }
        data_type::FLOAT => t.float_data.clone(),
        data_type::DOUBLE if !t.raw_data.is_empty() => {
            if t.raw_data.len() != count.saturating_mul(8) {
                return Err(bad(format!("{} raw bytes for shape {:?} of DOUBLE", t.raw_data.len(), t.dims)));
            }
            t.raw_data
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32)
                .collect()
        }
        data_type::DOUBLE => t.double_data.iter().map(|v| *v as f32).collect(),
        _ => return Ok(None),
    };
    if values.len() != count {
        return Err(bad(format!("{} values for shape {:?}", values.len(), t.dims)));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("value {i} is not finite")));
    }
    Ok(Some(Constant { dims, values }))
}

/// How a node is named in errors: its name, or its position and first output.
fn label(k: usize, node: &NodeProto) -> String {
    if node.name.is_empty() {
        format!("#{k} (output {:?})", node.output.first().map(String::as_str).unwrap_or(""))
    } else {
        node.name.clone()
    }
}

/// The attribute `name` of `node`.
fn attr<'n>(node: &'n NodeProto, name: &str) -> Option<&'n super::proto::AttributeProto> {
    node.attribute.iter().find(|a| a.name == name)
}

/// A dense layer being read.
struct Dense {
    inputs: usize,
    outputs: usize,
    /// `[outputs, inputs]` row-major.
    weight: Vec<f32>,
    bias: Vec<f32>,
    activation: Option<Activation>,
}

/// A normaliser step before the first layer: `x - c` (Sub), `x + c`, `x / c`, `x * c`.
#[derive(Clone, Copy)]
enum Pre {
    Sub,
    Add,
    Div,
    Mul,
}

/// The one graph input that is not an initializer, and its width.
fn graph_input<'g>(
    graph: &'g GraphProto,
    constants: &HashMap<String, Option<Constant>>,
) -> Result<(&'g ValueInfoProto, usize), OnnxError> {
    let inputs: Vec<&ValueInfoProto> =
        graph.input.iter().filter(|v| !constants.contains_key(&v.name)).collect();
    let [input] = inputs[..] else {
        let names: Vec<&str> = inputs.iter().map(|v| v.name.as_str()).collect();
        return Err(OnnxError::Graph(format!(
            "{} inputs ({}): a policy has one, the observation",
            names.len(),
            names.join(", ")
        )));
    };
    let bad = |why: &str| OnnxError::Graph(format!("input {:?}: {why}", input.name));
    let tensor =
        input.r#type.as_ref().and_then(|t| t.tensor_type.as_ref()).ok_or_else(|| bad("not a tensor"))?;
    if tensor.elem_type != data_type::FLOAT {
        return Err(bad(&format!("element type {} (float, 1, is read)", tensor.elem_type)));
    }
    let dims = &tensor.shape.as_ref().ok_or_else(|| bad("its shape is not given"))?.dim;
    let [batch, width] = &dims[..] else {
        return Err(bad(&format!("rank {}: [batch, width] is read", dims.len())));
    };
    if !matches!(batch.dim_value, None | Some(1)) {
        return Err(bad(&format!("batch dimension {}: 1 or dynamic is read", batch.dim_value.unwrap_or(0))));
    }
    let width = match width.dim_value {
        Some(w) if w > 0 => w as usize,
        _ => return Err(bad("its width (the second dimension) is not a fixed size")),
    };
    Ok((input, width))
}

/// Reads `graph` as a chain of dense layers with a normaliser before them.
pub fn read(graph: &GraphProto) -> Result<Network, OnnxError> {
    // Initializers and Constant nodes' outputs; `None` for one of a type not read.
    let mut constants: HashMap<String, Option<Constant>> = HashMap::new();
    for t in &graph.initializer {
        constants.insert(t.name.clone(), tensor_values(t, &format!("initializer {:?}", t.name))?);
    }
    let (input, width) = graph_input(graph, &constants)?;
    let mut current = input.name.clone();
    let mut pre: Vec<(Pre, Constant, String, String)> = Vec::new();
    let mut dense: Vec<Dense> = Vec::new();

    for (k, node) in graph.node.iter().enumerate() {
        let name = label(k, node);
        let op = node.op_type.as_str();
        let refuse = |why: String| OnnxError::Unsupported { node: name.clone(), op: op.to_string(), why };
        if !(node.domain.is_empty() || node.domain == "ai.onnx") {
            return Err(refuse(format!("operator domain {:?} (the default one is read)", node.domain)));
        }
        let [out] = &node.output[..] else {
            return Err(refuse(format!("{} outputs (one is read)", node.output.len())));
        };
        if op == "Constant" {
            let value = constant_node(node, &name)?;
            constants.insert(out.clone(), value);
            continue;
        }
        // Which inputs are the network's value and which are constants.
        let mut data = None;
        let mut consts: Vec<(usize, Constant)> = Vec::new();
        for (i, v) in node.input.iter().enumerate() {
            if v.is_empty() {
                continue; // an omitted optional input
            }
            if *v == current {
                if data.replace(i).is_some() {
                    return Err(refuse("it reads the network's value twice".into()));
                }
            } else if let Some(c) = constants.get(v) {
                let c = c.clone().ok_or_else(|| refuse(format!("input {v:?} is not a float tensor")))?;
                consts.push((i, c));
            } else {
                return Err(refuse(format!(
                    "input {v:?} is neither the chain's value ({current:?}) nor a constant: only a \
                     chain from the one input to the one output is read"
                )));
            }
        }
        let Some(di) = data else {
            // All constants: evaluate (elementwise, equal shapes or a scalar).
            let value = fold(op, &consts).map_err(refuse)?;
            constants.insert(out.clone(), Some(value));
            continue;
        };
        let arg = |i: usize| consts.iter().find(|(j, _)| *j == i).map(|(_, c)| c);
        let last = dense.last_mut();
        match op {
            "Identity" => {}
            "Gemm" | "MatMul" => {
                if di != 0 {
                    return Err(refuse("the network's value must be the first operand".into()));
                }
                let b = arg(1).ok_or_else(|| refuse("no constant weight".into()))?;
                let [r, c] = b.dims[..] else {
                    return Err(refuse(format!("weight of shape {:?}: 2 dimensions are read", b.dims)));
                };
                let int = |a: &str, d: i64| attr(node, a).map_or(d, |a| a.i);
                let float = |a: &str, d: f32| attr(node, a).map_or(d, |a| a.f);
                let (trans_a, trans_b) =
                    if op == "Gemm" { (int("transA", 0), int("transB", 0)) } else { (0, 0) };
                if trans_a != 0 {
                    return Err(refuse("transA = 1 (the input transposed) is not read".into()));
                }
                let (alpha, beta) =
                    if op == "Gemm" { (float("alpha", 1.0), float("beta", 1.0)) } else { (1.0, 1.0) };
                // Firmware order: [outputs, inputs].
                let (outputs, inputs) = if trans_b != 0 { (r, c) } else { (c, r) };
                let mut weight = vec![0.0f32; outputs * inputs];
                for o in 0..outputs {
                    for i in 0..inputs {
                        let v =
                            if trans_b != 0 { b.values[o * inputs + i] } else { b.values[i * outputs + o] };
                        weight[o * inputs + i] = if alpha == 1.0 { v } else { alpha * v };
                    }
                }
                let expected = last.as_ref().map_or(width, |d| d.outputs);
                if inputs != expected {
                    return Err(refuse(format!(
                        "the weight takes {inputs} values, the chain has {expected}"
                    )));
                }
                let mut bias = vec![0.0f32; outputs];
                if let Some(c) = arg(2) {
                    let c = broadcast(c, outputs).map_err(|w| refuse(format!("bias C: {w}")))?;
                    for (b, v) in bias.iter_mut().zip(c) {
                        *b = if beta == 1.0 { v } else { beta * v };
                    }
                }
                if let Some(prev) = last {
                    prev.activation.get_or_insert(Activation::Identity);
                }
                dense.push(Dense { inputs, outputs, weight, bias, activation: None });
            }
            "Add" | "Sub" | "Mul" | "Div" => {
                let c = consts
                    .first()
                    .map(|(_, c)| c.clone())
                    .ok_or_else(|| refuse("no constant operand".into()))?;
                if (op == "Sub" || op == "Div") && di != 0 {
                    return Err(refuse(format!("constant {op} value (the value must be the first operand)")));
                }
                match last {
                    None => {
                        let step = match op {
                            "Add" => Pre::Add,
                            "Sub" => Pre::Sub,
                            "Mul" => Pre::Mul,
                            _ => Pre::Div,
                        };
                        pre.push((step, c, name.clone(), op.to_string()));
                    }
                    Some(d) if d.activation.is_none() && (op == "Add" || op == "Sub") => {
                        // A bias (MatMul + Add), or a second one.
                        let c = broadcast(&c, d.outputs).map_err(|w| refuse(format!("bias: {w}")))?;
                        let sign = if op == "Add" { 1.0 } else { -1.0 };
                        for (b, v) in d.bias.iter_mut().zip(c) {
                            *b += sign * v;
                        }
                    }
                    Some(_) => {
                        return Err(refuse(
                            "after the first layer only a bias (Add right after Gemm or MatMul) is read; \
                             scaling is read before the first layer, as a normaliser"
                                .into(),
                        ))
                    }
                }
            }
            "Elu" | "Relu" | "LeakyRelu" | "Tanh" => {
                let Some(d) = last else {
                    return Err(refuse("an activation before the first layer".into()));
                };
                if d.activation.is_some() {
                    return Err(refuse("a second activation after one layer".into()));
                }
                let alpha = |dflt: f32| attr(node, "alpha").map_or(dflt, |a| a.f);
                d.activation = Some(match op {
                    "Elu" => Activation::Elu(alpha(1.0)),
                    "Relu" => Activation::Relu,
                    "LeakyRelu" => Activation::LeakyRelu(alpha(0.01)),
                    _ => Activation::Tanh,
                });
            }
            _ => return Err(refuse(
                "the ops read are Gemm, MatMul, Add, Sub, Mul, Div, Elu, Relu, LeakyRelu, Tanh, Identity \
                     and Constant"
                    .into(),
            )),
        }
        current = out.clone();
    }

    let [output] = &graph.output[..] else {
        return Err(OnnxError::Graph(format!(
            "{} outputs: a policy has one, the action",
            graph.output.len()
        )));
    };
    if output.name != current {
        return Err(OnnxError::Graph(format!(
            "the output {:?} is not the end of the chain from the input ({current:?})",
            output.name
        )));
    }
    if dense.is_empty() {
        return Err(OnnxError::Graph("no Gemm or MatMul layer".into()));
    }
    let normaliser = if pre.is_empty() { None } else { Some(normaliser(&pre, width)?) };
    let mut layers = Vec::with_capacity(dense.len());
    let mut params = Vec::new();
    for (k, d) in dense.iter().enumerate() {
        let w = |n: usize| u16::try_from(n).map_err(|_| OnnxError::Graph(format!("layer {k}: width {n}")));
        layers.push(Layer {
            inputs: w(d.inputs)?,
            outputs: w(d.outputs)?,
            activation: d.activation.unwrap_or(Activation::Identity),
        });
        params.extend_from_slice(&d.weight);
        params.extend_from_slice(&d.bias);
    }
    let constants = constants.into_iter().filter_map(|(k, v)| v.map(|v| (k, v))).collect();
    Ok(Network {
        input: input.name.clone(),
        output: output.name.clone(),
        layers,
        params,
        normaliser,
        constants,
    })
}

/// A `Constant` node's value (`value`, `value_float` or `value_floats`); `None` for one of a
/// type not read.
fn constant_node(node: &NodeProto, name: &str) -> Result<Option<Constant>, OnnxError> {
    let refuse =
        |why: &str| OnnxError::Unsupported { node: name.to_string(), op: "Constant".into(), why: why.into() };
    let [a] = &node.attribute[..] else {
        return Err(refuse("a Constant has one attribute"));
    };
    match (a.name.as_str(), a.r#type) {
        ("value", attribute_type::TENSOR) | ("value", 0) => {
            let t = a.t.as_ref().ok_or_else(|| refuse("no tensor in `value`"))?;
            tensor_values(t, &format!("Constant {name:?}"))
        }
        ("value_float", _) => Ok(Some(Constant { dims: vec![], values: vec![a.f] })),
        ("value_floats", _) => Ok(Some(Constant { dims: vec![a.floats.len()], values: a.floats.clone() })),
        ("value_int" | "value_ints", attribute_type::INT | 7) => Ok(None),
        (other, _) => {
            Err(refuse(&format!("attribute {other:?} (value, value_float, value_floats are read)")))
        }
    }
}

/// `n` values from a scalar, `[n]` or `[1, n]`.
fn broadcast(c: &Constant, n: usize) -> Result<Vec<f32>, String> {
    if c.len() == 1 {
        return Ok(vec![c.values[0]; n]);
    }
    if c.len() == n && c.dims.iter().filter(|d| **d != 1).count() == 1 {
        return Ok(c.values.clone());
    }
    Err(format!("shape {:?}, expected a scalar, [{n}] or [1, {n}]", c.dims))
}

/// Evaluates an elementwise op of constants (equal shapes, or one a scalar).
fn fold(op: &str, consts: &[(usize, Constant)]) -> Result<Constant, String> {
    let f: fn(f32, f32) -> f32 = match op {
        "Add" => |a, b| a + b,
        "Sub" => |a, b| a - b,
        "Mul" => |a, b| a * b,
        "Div" => |a, b| a / b,
        "Identity" => return consts.first().map(|(_, c)| c.clone()).ok_or_else(|| "no input".to_string()),
        _ => {
            return Err(
                "it reads only constants, and only Add, Sub, Mul, Div of constants are evaluated".into()
            )
        }
    };
    let [(_, a), (_, b)] = consts else {
        return Err(format!("{} operands (two are read)", consts.len()));
    };
    let (dims, n) = if a.len() >= b.len() { (a.dims.clone(), a.len()) } else { (b.dims.clone(), b.len()) };
    let (x, y) = (broadcast(a, n)?, broadcast(b, n)?);
    let values: Vec<f32> = x.iter().zip(&y).map(|(p, q)| f(*p, *q)).collect();
    if values.iter().any(|v| !v.is_finite()) {
        return Err("the constant result is not finite".into());
    }
    Ok(Constant { dims, values })
}

/// The normaliser `(x - mean) / divisor` of the steps before the first layer, as the image's
/// mean and variance (`divisor^2 - 1e-8`, computed in f64).
fn normaliser(
    pre: &[(Pre, Constant, String, String)],
    width: usize,
) -> Result<(Vec<f32>, Vec<f32>), OnnxError> {
    // y = (x - m) / d, from m = 0, d = 1.
    let (mut m, mut d) = (vec![0.0f64; width], vec![1.0f64; width]);
    for (step, c, node, op) in pre {
        let c = broadcast(c, width).map_err(|why| OnnxError::Unsupported {
            node: node.clone(),
            op: op.clone(),
            why: format!("a normaliser constant of {why}"),
        })?;
        for i in 0..width {
            let v = f64::from(c[i]);
            match step {
                Pre::Sub => m[i] += v * d[i],
                Pre::Add => m[i] -= v * d[i],
                Pre::Div => d[i] *= v,
                Pre::Mul => d[i] /= v,
            }
        }
    }
    let eps = f64::from(firmware::policy::NORM_EPSILON);
    let mut var = Vec::with_capacity(width);
    for i in 0..width {
        let v = d[i] * d[i] - eps;
        if !(d[i] > 0.0 && v > 0.0 && v.is_finite() && m[i].is_finite()) {
            return Err(OnnxError::Normaliser {
                index: i,
                why: format!(
                    "it divides by {:e}: the firmware's normaliser divides by sqrt(var + 1e-8), \
                     a positive divisor above 1e-4",
                    d[i]
                ),
            });
        }
        var.push(v as f32);
    }
    Ok((m.into_iter().map(|v| v as f32).collect(), var))
}
