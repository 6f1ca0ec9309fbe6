//! `cargo run -p understudy-onnx --example tflite2onnx -- MODEL.tflite MODEL.onnx`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, output] = args.as_slice() else {
        return Err("usage: tflite2onnx MODEL.tflite MODEL.onnx".into());
    };
    let bytes = std::fs::read(input).map_err(|e| format!("{input}: {e}"))?;
    let onnx = understudy_onnx::tflite_to_onnx(&bytes).map_err(|e| format!("{input}: {e}"))?;
    let partial = format!("{output}.partial");
    std::fs::write(&partial, onnx)?;
    std::fs::rename(&partial, output)?;
    Ok(())
}
