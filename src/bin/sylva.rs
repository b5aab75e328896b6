fn main() { println!("sylva CLI: under construction"); }
